"""py_trees' blackboard-value checks with feedback a person can read.

py_trees' ``CheckBlackboardVariableValue`` reports ``'/flie/explore/target' comparison succeeded
[v: ViewPose(position=array([...]), yaw=...)][e: None]``; these subclasses (same names) decide as
py_trees does and say ``/flie/explore/target != none: holds, is (1.12, -0.04, 0.96) yaw -2°``.
The mission loader builds them for the YAML names ``CheckBlackboardVariableValue`` and
``WaitForBlackboardVariableValue``.
"""

from __future__ import annotations

import operator

import py_trees
from py_trees.common import Status

from flie_bt.behaviours import formatting

SYMBOLS = {
    operator.eq: "==",
    operator.ne: "!=",
    operator.lt: "<",
    operator.le: "<=",
    operator.gt: ">",
    operator.ge: ">=",
}


class CheckBlackboardVariableValue(py_trees.behaviours.CheckBlackboardVariableValue):
    """SUCCESS when ``variable operator value`` holds, else FAILURE (also when the variable is missing)."""

    def update(self) -> Status:
        status = super().update()
        if not self.feedback_message.startswith(f"'{self.check.variable}' comparison"):
            return status  # a missing key or attribute: py_trees' message names no value
        actual = self.blackboard.get(self.key)
        if self.key_attributes:
            actual = operator.attrgetter(self.key_attributes)(actual)
        symbol = SYMBOLS.get(self.check.operator, getattr(self.check.operator, "__name__", "?"))
        expected = formatting.value(self.check.value_generator())
        verdict = "holds" if status == Status.SUCCESS else "fails"
        self.feedback_message = (
            f"{self.check.variable} {symbol} {expected}: {verdict}, is {formatting.value(actual)}"
        )
        return status


class WaitForBlackboardVariableValue(
    py_trees.behaviours.WaitForBlackboardVariableValue, CheckBlackboardVariableValue
):
    """RUNNING until ``variable operator value`` holds, then SUCCESS (the check's message above)."""
