"""Carrying plans out: the fast executors open loop (``open_loop``), the Panda or the fast executors in closed loop (``closed_loop``), recordings."""

from tamp.execution.closed_loop import execute_closed_loop, execute_with_robot, observed_probabilities
from tamp.execution.open_loop import execute_plan, true_literals
from tamp.execution.recording import FrameRecorder, write_record

__all__ = ["FrameRecorder", "execute_closed_loop", "execute_plan", "execute_with_robot", "observed_probabilities", "true_literals", "write_record"]
