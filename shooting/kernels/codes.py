"""Integer return codes of the compiled kernels.

The Python layer (:mod:`shooting.solver`) maps them to solver statuses.
"""

OK = 0
#: A state, stage or residual became NaN or infinite.
NONFINITE = 1
#: The adaptive step size fell below the resolvable limit.
STEP_UNDERFLOW = 2
#: The step budget of the adaptive grid was exhausted.
MAX_STEPS = 3
#: A user kernel (rhs, boundary or interior) returned a non-zero code.
USER_ERROR = 4
#: An arc has non-positive length (switching times out of order).
NONPOSITIVE_ARC = 5

DESCRIPTIONS = {
    OK: "ok",
    NONFINITE: "a state or residual became NaN or infinite during integration",
    STEP_UNDERFLOW: "the adaptive step size underflowed",
    MAX_STEPS: "the adaptive integrator exhausted its step budget (raise max_steps)",
    USER_ERROR: "a user kernel (rhs, boundary or interior) returned a non-zero code",
    NONPOSITIVE_ARC: "an arc has non-positive length: the switching times are out of order",
}
