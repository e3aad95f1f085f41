"""USD caches: stage metadata, time samples, atomic writes, partial runs, bounded saves."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.errors import SimulationError, ValidationError
from warpanim.io.usd_cache import UsdCache


def _write(path, frames=5, n=10, chunk=2, fps=30.0):
    rng = np.random.default_rng(0)
    data = [rng.normal(size=(n + f, 3)).astype(np.float32) for f in range(frames)]
    with UsdCache(path, fps=fps, chunk_frames=chunk) as cache:
        tr = cache.points("/World/P")
        for f, p in enumerate(data):
            tr.write(f, p, velocities=2 * p, widths=0.1, ids=np.arange(len(p)) + 100)
            cache.end_frame(f)
    return data


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_cache_has_stage_metadata_and_every_frames_samples(tmp_path, ext):
    path = tmp_path / f"c{ext}"
    data = _write(path)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 30.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 4.0)
    assert stage.GetDefaultPrim().GetPath() == "/World"
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/P"))
    assert pts.GetPointsAttr().GetTimeSamples() == [0, 1, 2, 3, 4]
    for f, p in enumerate(data):
        np.testing.assert_array_equal(np.asarray(pts.GetPointsAttr().Get(f)), p)
        np.testing.assert_array_equal(np.asarray(pts.GetVelocitiesAttr().Get(f)), 2 * p)
        assert list(pts.GetIdsAttr().Get(f)) == list(range(100, 100 + len(p)))
        assert np.allclose(pts.GetWidthsAttr().Get(f), 0.1)
        lo, hi = np.asarray(pts.GetExtentAttr().Get(f))
        np.testing.assert_allclose(lo, p.min(0) - 0.05, atol=1e-6)
        np.testing.assert_allclose(hi, p.max(0) + 0.05, atol=1e-6)
    assert stage.GetRootLayer().GetFileFormat().formatId == ext[1:]


def test_incremental_saves_give_the_same_file_contents_as_one_save(tmp_path):
    a, b = tmp_path / "a.usdc", tmp_path / "b.usdc"
    _write(a, frames=9, chunk=2)
    _write(b, frames=9, chunk=1000)
    sa, sb = Usd.Stage.Open(str(a)), Usd.Stage.Open(str(b))
    for f in range(9):
        pa = sa.GetPrimAtPath("/World/P").GetAttribute("points").Get(f)
        pb = sb.GetPrimAtPath("/World/P").GetAttribute("points").Get(f)
        np.testing.assert_array_equal(np.asarray(pa), np.asarray(pb))


def test_nothing_appears_at_the_output_path_until_the_cache_closes(tmp_path):
    path = tmp_path / "run.usdc"
    cache = UsdCache(path, chunk_frames=1)
    tr = cache.points("/World/P")
    for f in range(3):
        tr.write(f, np.zeros((4, 3)))
        cache.end_frame(f)
    assert not path.exists()
    hidden = [p.name for p in tmp_path.iterdir()]
    assert len(hidden) == 1 and hidden[0].startswith(".run.tmp-")
    cache.close()
    assert path.exists() and [p.name for p in tmp_path.iterdir()] == ["run.usdc"]


def test_a_failed_run_leaves_a_marked_partial_file_and_no_output(tmp_path):
    path = tmp_path / "run.usdc"
    with pytest.raises(RuntimeError, match="boom"):
        with UsdCache(path) as cache:
            tr = cache.points("/World/P")
            for f in range(3):
                tr.write(f, np.ones((2, 3)) * f)
                cache.end_frame(f)
            raise RuntimeError("boom")
    assert not path.exists()
    partial = tmp_path / "run.partial.usdc"
    stage = Usd.Stage.Open(str(partial))
    data = stage.GetRootLayer().customLayerData
    assert data["warpanim:partial"] is True and "boom" in data["warpanim:error"]
    assert stage.GetPrimAtPath("/World/P").GetAttribute("points").GetTimeSamples() == [0, 1, 2]


def test_non_finite_points_are_refused_and_never_written(tmp_path):
    path = tmp_path / "nan.usdc"
    p = np.zeros((6, 3))
    p[4, 2] = np.nan
    with pytest.raises(SimulationError, match=r"/World/P: frame 7: points\[4\] is not finite"):
        with UsdCache(path) as cache:
            cache.points("/World/P").write(7, p)
    assert sorted(f.name for f in tmp_path.iterdir()) == []  # no frame was complete: no partial, no temp file


def test_unknown_extension_and_bad_fps_are_refused(tmp_path):
    with pytest.raises(ValidationError, match="unknown extension"):
        UsdCache(tmp_path / "x.abc")
    with pytest.raises(ValidationError, match="fps"):
        UsdCache(tmp_path / "x.usdc", fps=0)
