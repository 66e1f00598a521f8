"""Results do not depend on the thread count: the small compaction
(examples/compaction/small.toml, 300 steps of 1 µs; its grains touch from the start) on 1 and 2
threads writes the same series.csv and contact network files, byte for byte, as the file sets it
(bilinear, the gap rule) and with the defaults (quadratic B-splines, point contacts).

Reference: bitwise equality. Grains are solved independently in parallel,
contacts are detected pair by pair and sorted by (α, β, node) before the
contact update, the pairs of one colour of the Gauss–Seidel sweeps (which share
no grain) update in parallel without touching each other's data, and every
reduction runs in a fixed order, so the number of threads cannot change a
single bit.
"""

import pytest

from softgrain.cli import main

from ..conftest import ROOT

SMALL = ROOT / "examples" / "compaction" / "small.toml"
#: Two threads want both cores: beside another test's work the 2-thread run took 17 s instead of 4.5 s.
pytestmark = pytest.mark.whole_machine


@pytest.mark.parametrize(
    "detection, shape, end", [("gap", "bilinear", "3e-4"), ("point", "quadratic_bspline", "1e-4")]
)
def test_one_and_two_threads_agree_bit_for_bit(tmp_path, detection, shape, end):
    """With point contacts too (100 steps): the contacts at the points of both grains of a
    pair are detected pair by pair and sorted by (α, β, grain, point)."""
    outs = []
    for threads in (1, 2):
        out = tmp_path / f"threads{threads}"
        args = ["run", str(SMALL), "-o", str(out), "-q", "--threads", str(threads), "--set", f"time.end={end}",
                "--set", "output.every=10", "--set", "output.vtk_every=100",
                "--set", f"solver.contact_detection={detection}",
                "--set", f"discretisation.shape_functions={shape}"]  # fmt: skip
        assert main(args) == 0
        outs.append(out)
    one, two = outs
    assert (one / "series.csv").read_bytes() == (two / "series.csv").read_bytes()
    files = sorted(p.name for p in (one / "contacts").iterdir())
    assert files and files == sorted(p.name for p in (two / "contacts").iterdir())
    for name in files:
        assert (one / "contacts" / name).read_bytes() == (two / "contacts" / name).read_bytes(), name
