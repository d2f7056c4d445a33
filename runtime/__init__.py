"""quadpath: coordinated path-following control of quadcopters (Kim, Pyrkin, Borisov).

`quadpath.normal_form` evaluates the exact normal form (eq. 12) from the generated functions; the
submodules hold the paths, projection, plant, observer, controllers, simulation and CLI.
"""

from quadpath.normal_form import NormalFormResult, deviations, nominal_b, normal_form, normal_form_batch

__all__ = ["NormalFormResult", "deviations", "nominal_b", "normal_form", "normal_form_batch"]
