"""runtime/decoder/termination.py: when a statement has settled (the docs campaign's C4
and C5: a free axis tilted into the contact's normal, a free axis dithering by a count of
the wrist sensor)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def _endings(script: str) -> list[str]:
    """How each statement of ``script`` ended, run as ``cosmos run`` runs it."""
    from cosmos_lang.running.session import Session

    r = Session().execute(script, handle_sigint=False)
    assert r.ok, r.fault
    return [st.ended for st in r.statements]


def test_a_press_after_a_tilted_free_axis_settles() -> None:
    """`free x` in a force frame turned 10° about y: x′ is 10° into the table's normal, so
    under the 20 N press along z′ it reads sin 10° of the normal force (3.5 N), which no
    yielding removes; it had to read 0 ± 0.25 N to settle and the press timed out ("not
    settled within 2 s"). A free axis has no set-point: flat and still is settled."""
    ended = _endings("sensor wrist\ncontact z at -2in/s\nframe force rotate y 10deg\n"
                     "free x for 1000ms\nforce z -4.5lb until settled timeout 2000ms\n")
    assert ended[-1] == "settled"


def test_free_axes_dithering_by_a_count_of_the_wrist_sensor_settle() -> None:
    """The UR10's wrist: after the contact the free x reading dithers −1…+2 counts of
    0.147 N about 0 (0.44 N spread, over the 0.25 N floor) for as long as it runs."""
    ended = _endings(f"sensor wrist\nrobot {ROOT / 'examples/robots/ur10.toml'}\n"
                     "contact z at -0.5in/s\nfree x y until settled timeout 2s\n")
    assert ended[-1] == "settled"
