"""Exceptions raised by pbgrid."""

__all__ = ["ConvergenceError"]


class ConvergenceError(RuntimeError):
    """A nonlinear solve stopped before meeting its tolerance.

    Attributes
    ----------
    residual : float
        Final residual norm.
    target : float
        The residual norm that was asked for.
    iterations : int
        Cycles (multigrid) or sweeps (SOR) done.
    """

    def __init__(self, message: str, residual: float, target: float, iterations: int):
        super().__init__(message)
        self.residual = residual
        self.target = target
        self.iterations = iterations
