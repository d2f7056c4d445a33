# Cortex-M4F proof of the quadpath C controller, and its host counterparts.
#
#   make -C embedded            cross-compile the float controller, fly the closed-loop test under
#                               qemu-system-arm (mps2-an386) and check it against the host double
#                               run; check the image has no double helpers; print sizes and stack
#   make -C embedded callgrind  host instructions per qp_step (double), valgrind callgrind
#   make -C embedded fuzz       ASan + UBSan fuzz of qp_step, double and float (FUZZ_N random inputs each)
#   make -C embedded clean
#
# Figures are also written as JSON into $(BUILD) (read by bench/report.py): m4_run.json
# (instructions per step, stack, verdict), sizes.json (bytes linked per object), float_check.json
# (double-precision symbols), callgrind.json (host instructions per step), flight_gains.json.
#
# The controller sources come from generated/ (quadpath.control.c_controller.controller_source_dir()).

PYTHON ?= python3
CC ?= cc
ARM_CC ?= arm-none-eabi-gcc
ARM_NM ?= arm-none-eabi-nm
ARM_SIZE ?= arm-none-eabi-size
QEMU ?= qemu-system-arm
VALGRIND ?= valgrind
BUILD ?= build
SCENARIO ?= flight_helix.toml
FUZZ_N ?= 200000
FUZZ_SEED ?= 12345
REFERENCE ?= $(BUILD)/flight_reference.h

QP_SRC := $(shell $(PYTHON) -c "from quadpath.control.c_controller import controller_source_dir; print(controller_source_dir())")
ifeq ($(QP_SRC),)
$(error could not locate the rendered controller (is quadpath installed for $(PYTHON)?))
endif

# the plant: the flight engine's (quadpath.flight.engine, qp_plant.c), the arithmetic of the Python plant
ENGINE_SRC := $(shell $(PYTHON) -c "from quadpath.flight.engine import ENGINE_DIR; print(ENGINE_DIR)")

# the flight's qp_init arguments: params, quadpath.control.tuning.default_gains() and the observer
# tables Python computes for them, written as a header (flight_gains.py, quadpath.control.c_config)
TUNING := $(shell $(PYTHON) -c "import quadpath.control.tuning as t, quadpath.control.c_config as c, quadpath.control.observer as o; print(t.__file__, c.__file__, o.__file__)")
GAINS = $(BUILD)/flight_gains.h

CURVE_DIR = $(BUILD)/curve
CURVE = $(CURVE_DIR)/qp_curve.c
CONTROLLER = $(QP_SRC)/quadpath_controller.c $(QP_SRC)/qp_spline.c
# optional source: observer tables on the device (the fuzz re-initialises with random k and dt)
OBSERVER_EXPM = $(QP_SRC)/qp_observer_expm.c
MODEL_HOST = $(QP_SRC)/host/quadpath_model.c
MODEL_F32 = $(QP_SRC)/embedded/quadpath_model_f32.c
HARNESS = flight.c $(ENGINE_SRC)/qp_plant.c
DEPS = $(wildcard $(QP_SRC)/*.h $(QP_SRC)/*.c $(QP_SRC)/host/* $(QP_SRC)/embedded/*) flight.h $(ENGINE_SRC)/qp_plant.h $(HARNESS) Makefile $(GAINS)

STRICT = -std=c99 -O2 -Wall -Wextra -Werror -pedantic
GENERATED = -std=c99 -O2 -Wall -Wextra -Wno-unused-parameter
# own float code writes every literal QP_R(...); only CasADi's model needs -fsingle-precision-constant
FLOAT = -DQP_SINGLE
FLOAT_MODEL = -DQP_SINGLE -fsingle-precision-constant
INC_HOST = -I$(QP_SRC) -I$(QP_SRC)/host -I$(ENGINE_SRC) -I$(CURVE_DIR) -I$(BUILD) -I.
INC_F32 = -I$(QP_SRC) -I$(QP_SRC)/embedded -I$(ENGINE_SRC) -I$(CURVE_DIR) -I$(BUILD) -I.
M4 = -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -ffunction-sections -fdata-sections
M4_OBJ = $(BUILD)/m4
M4_OWN = quadpath_controller qp_spline qp_curve flight qp_plant m4_main semihost
M4_OBJECTS = $(M4_OWN:%=$(M4_OBJ)/%.o) $(M4_OBJ)/quadpath_model_f32.o $(M4_OBJ)/startup.o
CONTROLLER_OBJECTS = $(M4_OBJ)/quadpath_controller.o $(M4_OBJ)/qp_spline.o $(M4_OBJ)/quadpath_model_f32.o
ELF = $(BUILD)/quadpath_m4.elf
QEMU_FLAGS = -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
	-semihosting-config enable=on,target=native -icount shift=0

.PHONY: all check run nm-check sizes callgrind fuzz host clean

all: check

check: nm-check run sizes

$(CURVE): $(SCENARIO) $(QP_SRC)/qp_real.h
	@mkdir -p $(CURVE_DIR)
	$(PYTHON) -c "import sys; from quadpath.cli import main; sys.exit(main(sys.argv[1:]))" codegen-curve $(SCENARIO) --out $(CURVE_DIR)

$(GAINS): flight_gains.py $(TUNING)
	@mkdir -p $(BUILD)
	$(PYTHON) flight_gains.py $@ $(BUILD)/flight_gains.json
	@touch $@

# ---- host: double reference (and float) flights
$(BUILD)/host/model_double.o: $(MODEL_HOST)
	@mkdir -p $(BUILD)/host
	$(CC) $(GENERATED) -I$(QP_SRC)/host -c $< -o $@

$(BUILD)/host/model_float.o: $(MODEL_F32)
	@mkdir -p $(BUILD)/host
	$(CC) $(GENERATED) $(FLOAT_MODEL) -I$(QP_SRC)/embedded -c $< -o $@

$(BUILD)/flight_host_double: $(CURVE) $(DEPS) flight_host.c $(BUILD)/host/model_double.o
	$(CC) $(STRICT) -g $(INC_HOST) $(CONTROLLER) $(CURVE) $(HARNESS) flight_host.c $(BUILD)/host/model_double.o -lm -o $@

$(BUILD)/flight_host_float: $(CURVE) $(DEPS) flight_host.c $(BUILD)/host/model_float.o
	$(CC) $(STRICT) -g $(FLOAT) -Wdouble-promotion $(INC_F32) $(CONTROLLER) $(CURVE) $(HARNESS) flight_host.c $(BUILD)/host/model_float.o -lm -o $@

$(BUILD)/flight_reference.h: $(BUILD)/flight_host_double
	$(abspath $(BUILD))/flight_host_double $@

host: $(BUILD)/flight_reference.h $(BUILD)/flight_host_float
	$(abspath $(BUILD))/flight_host_float

# ---- Cortex-M4F image (float)
$(M4_OBJ)/quadpath_controller.o: $(QP_SRC)/quadpath_controller.c $(DEPS)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(STRICT) $(FLOAT) -Wdouble-promotion -fstack-usage $(INC_F32) -c $< -o $@

$(M4_OBJ)/qp_spline.o: $(QP_SRC)/qp_spline.c $(DEPS)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(STRICT) $(FLOAT) -Wdouble-promotion -fstack-usage $(INC_F32) -c $< -o $@

$(M4_OBJ)/qp_curve.o: $(CURVE) $(DEPS)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(STRICT) $(FLOAT) -Wdouble-promotion -fstack-usage $(INC_F32) -c $< -o $@

$(M4_OBJ)/qp_plant.o: $(ENGINE_SRC)/qp_plant.c $(DEPS)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(STRICT) $(FLOAT) -Wdouble-promotion -fstack-usage $(INC_F32) -c $< -o $@

$(M4_OBJ)/quadpath_model_f32.o: $(MODEL_F32)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(GENERATED) $(FLOAT_MODEL) -fstack-usage -I$(QP_SRC)/embedded -c $< -o $@

$(M4_OBJ)/%.o: %.c $(DEPS) $(REFERENCE)
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) $(STRICT) $(FLOAT) -Wdouble-promotion -fstack-usage $(INC_F32) \
		-DQP_FLIGHT_REFERENCE='"$(abspath $(REFERENCE))"' -c $< -o $@

$(M4_OBJ)/startup.o: startup.c semihost.h
	@mkdir -p $(M4_OBJ)
	$(ARM_CC) $(M4) -std=c99 -Wall -Wextra -Werror -c $< -o $@

$(ELF): $(M4_OBJECTS) mps2_an386.ld
	$(ARM_CC) $(M4) -nostartfiles -T mps2_an386.ld -Wl,--gc-sections -Wl,-Map=$(BUILD)/quadpath_m4.map $(M4_OBJECTS) -lm -lc -lgcc -o $@

# no double-precision helper (__aeabi_d*, conversions to/from double) and no double math call
nm-check: $(ELF)
	$(PYTHON) check_float_image.py --nm $(ARM_NM) --json $(BUILD)/float_check.json $(ELF)

# QEMU's exit code is the image's verdict (0 pass, 1 mismatch); timeout guards against a hang
run: $(ELF)
	@timeout 300 $(QEMU) $(QEMU_FLAGS) -kernel $(ELF) > $(BUILD)/m4_run.txt 2>&1; rc=$$?; \
	grep -v '^QP_FIGURES ' $(BUILD)/m4_run.txt; $(PYTHON) figures.py m4-run $(BUILD)/m4_run.txt $$rc $(BUILD)/m4_run.json; \
	if [ $$rc -ne 0 ]; then echo "embedded run FAILED (exit code $$rc)"; fi; exit $$rc

sizes: $(ELF)
	@echo "linked into the image (after --gc-sections), bytes:"
	@$(PYTHON) map_sizes.py --json $(BUILD)/sizes.json $(BUILD)/quadpath_m4.map quadpath_controller.o qp_spline.o quadpath_model_f32.o qp_curve.o
	@echo "whole image (controller, curve, plant, harness, libm):"
	@$(ARM_SIZE) $(ELF)
	@echo "static stack frames (-fstack-usage), bytes:"
	@cat $(M4_OBJ)/quadpath_controller.su $(M4_OBJ)/qp_spline.su $(M4_OBJ)/qp_curve.su \
		$(M4_OBJ)/quadpath_model_f32.su | grep -v normal_form | sort -t'	' -k2 -n -r | head -12

# ---- host instruction count of qp_step (double build, callgrind)
callgrind: $(BUILD)/flight_host_double
	$(VALGRIND) --tool=callgrind --callgrind-out-file=$(BUILD)/callgrind.out --toggle-collect=qp_step \
		$(abspath $(BUILD))/flight_host_double > /dev/null 2> $(BUILD)/callgrind.log
	@$(PYTHON) figures.py callgrind $(BUILD)/callgrind.out 10000 $(BUILD)/callgrind.json
	@ir=$$(grep -E '^(summary|totals):' $(BUILD)/callgrind.out | tail -1 | awk '{print $$2}'); \
	echo "host qp_step (double): $$ir instructions in 10000 steps (first one with the global search), $$((ir / 10000)) per step"

# ---- AddressSanitizer + UndefinedBehaviorSanitizer fuzz (host, double and float)
SAN = -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all

$(BUILD)/san/model_double.o: $(MODEL_HOST)
	@mkdir -p $(BUILD)/san
	$(CC) $(GENERATED) $(SAN) -I$(QP_SRC)/host -c $< -o $@

$(BUILD)/fuzz_double: fuzz_host.c $(CURVE) $(DEPS) $(BUILD)/san/model_double.o
	$(CC) $(STRICT) $(SAN) $(INC_HOST) $(CONTROLLER) $(OBSERVER_EXPM) $(CURVE) fuzz_host.c $(BUILD)/san/model_double.o -lm -o $@

$(BUILD)/san/model_float.o: $(MODEL_F32)
	@mkdir -p $(BUILD)/san
	$(CC) $(GENERATED) $(FLOAT_MODEL) $(SAN) -I$(QP_SRC)/embedded -c $< -o $@

$(BUILD)/fuzz_float: fuzz_host.c $(CURVE) $(DEPS) $(BUILD)/san/model_float.o
	$(CC) $(STRICT) $(FLOAT) $(SAN) $(INC_F32) $(CONTROLLER) $(OBSERVER_EXPM) $(CURVE) fuzz_host.c $(BUILD)/san/model_float.o -lm -o $@

fuzz: $(BUILD)/fuzz_double $(BUILD)/fuzz_float
	$(abspath $(BUILD))/fuzz_double $(FUZZ_N) $(FUZZ_SEED)
	$(abspath $(BUILD))/fuzz_float $(FUZZ_N) $(FUZZ_SEED)

clean:
	rm -rf $(BUILD)
