"""The one root error class of COSMOS, and the run-time faults.

It lives in ``runtime`` (not ``cosmos_lang``) because ``runtime`` never imports
the language, while the language's own errors derive from it too.
"""

from __future__ import annotations

from dataclasses import dataclass

from runtime.instructions import Source


class CosmosError(Exception):
    """Root of every error COSMOS raises on purpose (user mistakes, run-time faults)."""


@dataclass
class Fault(CosmosError):  # noqa: N818 -- a fault is what the paper and users call it
    """A run-time fault: the arm was stopped safely.

    ``kind`` is a short machine-readable tag (``no_contact``, ``force_limit``,
    ``contact_lost``, ``joint_limit``, ``singularity``, ``saturation``,
    ``diverged``, ``timeout``, ``not_reached``, ``interrupted``); ``message`` says what happened in
    words; ``source`` is the script line that was running; ``t_s`` the simulated
    time at which it was detected. ``cause`` is the statement that caused it when
    that is not the running one: a fault during or just after an impact names the
    statement whose motion made the contact (``SimConfig.impact_cause_window_s``).
    """

    kind: str
    message: str
    source: Source | None = None
    t_s: float | None = None
    cause: Source | None = None
    """The statement that caused the fault (the contact whose impact it followed), or
    None when the running statement is its own cause."""

    @property
    def cause_differs(self) -> bool:
        """A cause that is not the running line (what the message then names too)."""
        c, s = self.cause, self.source
        return c is not None and c.line > 0 and (s is None or (c.line, c.column, c.file) != (
            s.line, s.column, s.file))

    def __str__(self) -> str:
        if self.cause_differs:  # located at its cause; the running line said too
            c, s = self.cause, self.source
            assert c is not None
            out = f"{c}: fault: {self.message}, in the impact of this contact{self._when()}"
            if c.text:
                out += f"\n    {c.text.strip()}"
            if s is not None and s.line > 0:
                out += f"\n  while running line {s.line}" + (
                    f": {s.text.strip()}" if s.text else "")
            return out
        where = f"{self.source}: " if self.source is not None and self.source.line > 0 else ""
        line = f"\n    {self.source.text.strip()}" if self.source and self.source.text else ""
        return f"{where}fault: {self.message}{self._when()}{line}"

    def _when(self) -> str:
        return f" (t = {self.t_s:.3f} s)" if self.t_s is not None else ""
