"""ORCA lives in fepf_pymunk.controllers.orca; this name is kept for scripts that import it."""

from fepf_pymunk.controllers.orca import *  # noqa: F401,F403
from fepf_pymunk.controllers.orca import CIRCLE_SIDES, OrcaParams, OrcaPilot, OrcaSpace, _polygon, inflate  # noqa: F401
