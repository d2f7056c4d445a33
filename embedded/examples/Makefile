# The minimal host example of the C controller (host_example.c):
#   make -C embedded/examples run PYTHON=.venv/bin/python   (from the repository root)
# writes qp_curve.c/.h and qp_config.h for SCENARIO into $(BUILD), compiles with the host list of
# generated/sources.mk under -Wall -Wextra -Werror -pedantic, and runs it.
PYTHON ?= python3
CC ?= cc
BUILD ?= build
SCENARIO ?= ../../scenarios/circle.toml
CFLAGS ?= -O2 -Wall -Wextra -Werror -pedantic

include ../../generated/sources.mk

.PHONY: run clean

$(BUILD)/qp_config.h $(BUILD)/qp_curve.c: $(SCENARIO)
	@mkdir -p $(BUILD)
	$(PYTHON) -m quadpath.cli codegen-gains $(SCENARIO) --out $(BUILD)
	$(PYTHON) -m quadpath.cli codegen-curve $(SCENARIO) --out $(BUILD)

$(BUILD)/host_example: host_example.c $(BUILD)/qp_config.h $(BUILD)/qp_curve.c $(QUADPATH_HOST_SRCS)
	$(CC) $(CFLAGS) $(QUADPATH_HOST_CFLAGS) -I$(BUILD) host_example.c $(BUILD)/qp_curve.c $(QUADPATH_HOST_SRCS) \
		$(QUADPATH_LDFLAGS) -lm -o $@

run: $(BUILD)/host_example
	$(abspath $(BUILD))/host_example

clean:
	rm -rf $(BUILD)
