"""quadpath: coordinated path-following control of quadcopters (Kim, Pyrkin, Borisov).

`quadpath.normal_form` evaluates the exact normal form (eq. 12) from the generated functions; the
subpackages hold the paths, plant, controllers, simulation, scenarios, results and CLI.
"""

from quadpath.normal_form import NormalFormResult, deviations, nominal_b, normal_form, normal_form_batch

__version__ = "0.2.0"

__all__ = ["NormalFormResult", "__version__", "deviations", "nominal_b", "normal_form", "normal_form_batch"]
