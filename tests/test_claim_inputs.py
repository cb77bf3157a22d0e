"""bench.claim_inputs: the hole mask stored with a scene's reference, the
paired (interleaved) timing of a matrix's [timing] pairs, and how the
claims read them back. Nothing here asserts on a time."""

import json
import textwrap

import numpy as np
import pandas as pd
import pytest

from bench import claim_inputs as CI
from bench.timing import min_sample_seconds
from bench.matrix import MatrixError, load_matrix
from infra.paths import REPO_ROOT


def test_the_hole_mask_is_what_only_the_hidden_blocker_shadows():
    m = CI.hole_mask("scenes/fig21.toml", [48, 48])
    holes, with_, without = m["holes"], m["visibility_with"], m["visibility_without"]
    assert holes.shape == (48, 48) and holes.any()
    assert np.all(without[holes] - with_[holes] > CI.HOLE_MIN)
    # elsewhere on the same surfaces the hidden blocker changes nothing
    rest = m["same_surface"] & ~holes
    assert np.all(np.abs(without[rest] - with_[rest]) <= CI.HOLE_MIN)
    # the camera sees the hidden blocker itself in some pixels: not the same surface, never a hole
    assert (~m["same_surface"] & (with_ >= 0)).any()


def test_a_scene_without_a_hidden_object_has_no_mask():
    assert CI._has_hidden("scenes/fig15.toml") is None
    assert CI._has_hidden("scenes/fig21.toml") is not None


def matrix_file(tmp_path, pairs='[["polygonal_shadow_map", "light_buffer"]]'):
    p = tmp_path / "m.toml"
    p.write_text(textwrap.dedent(f"""\
        name = "pairs"
        [truth]
        spp = 0
        [timing]
        repeats = 3
        pairs = {pairs}
        [[group]]
        name = "g"
        scenes = ["fig21"]
        image_sizes = [24]
        [group.methods.polygonal_shadow_map]
        resolution = 48
        [group.methods.light_buffer]
        sectors = 8
        [group.methods.view_interpolation]
        views = 2
        resolution = 48
        """))
    return p


def test_matrix_pairs_are_checked(tmp_path):
    assert load_matrix(matrix_file(tmp_path)).pairs == (("polygonal_shadow_map", "light_buffer"),)
    with pytest.raises(MatrixError, match="timing.pairs"):
        load_matrix(matrix_file(tmp_path, '["polygonal_shadow_map"]'))
    with pytest.raises(MatrixError, match="timing.pairs"):
        load_matrix(matrix_file(tmp_path, '[["polygonal_shadow_map", "no_such_method"]]'))
    assert load_matrix("claims").pairs == (("polygonal_shadow_map", "light_buffer"),)
    assert load_matrix("paper").pairs == (("polygonal_shadow_map", "light_buffer", "table2"),)


def test_a_pair_limited_to_a_group_pairs_only_that_groups_cells(tmp_path):
    m = load_matrix(matrix_file(tmp_path, '[["polygonal_shadow_map", "light_buffer", "other"]]'))
    assert CI.paired_timings(m, tmp_path / "no-store-needed") == 0  # no cell of group "other": nothing read or run


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from bench.runner import run_matrix

    root = tmp_path_factory.mktemp("pairs")
    matrix = load_matrix(matrix_file(root))
    out = root / "store"
    mp = pytest.MonkeyPatch()
    try:
        mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
        run_matrix(matrix, out)
        CI.after_run(matrix, out)
    finally:
        mp.undo()
    return matrix, out


def test_records_keep_their_timed_samples(store):
    _, out = store
    for p in (out / "records").glob("*.json"):
        r = json.loads(p.read_text())
        assert len(r["render_samples"]) == 3 and r["timing"]["min_sample_seconds"] == min_sample_seconds()
        assert all(len(s["samples"]) == 3 and s["warm_min"] <= s["warm_median"] <= s["warm_max"]
                   for s in r["stages"])
        assert r["render_ci"][0] <= r["render_ci"][1]


def test_paired_timing_is_written_once_per_pair_and_kept_while_current(store):
    matrix, out = store
    pairs = CI.read_paired(out)
    assert len(pairs) == 1
    p = pairs[0]
    assert (p["method_a"], p["method_b"]) == ("polygonal_shadow_map", "light_buffer") and p["order"] == "a b a b ..."
    assert len(p["a"]["render_samples"]) == len(p["b"]["render_samples"]) == 3
    assert all(n >= 1 for n in p["a"]["iterations"])
    assert CI.paired_timings(matrix, out) == 0  # current: kept
    # a pair whose cell was recomputed (a new key) is not read back
    path = next((out / CI.PAIRED_DIR).glob("*.json"))
    stale = dict(json.loads(path.read_text()), key_a="another")
    path.write_text(json.dumps(stale))
    assert CI.read_paired(out) == []
    # the records a caller read already (the report's) are read as the store's own
    from results.store import read_store

    assert CI.read_paired(out, read_store(out).records) == []
    assert CI.paired_timings(matrix, out) == 1 and len(CI.read_paired(out)) == 1
    assert CI.read_paired(out, read_store(out).records) == CI.read_paired(out)


def test_the_claims_read_the_hole_mask_and_the_pairs_from_the_store(store):
    from results.store import read_store
    from reports.claims import HOLE_COLUMN, store_inputs

    _, out = store
    df = read_store(out).table()
    ref = df["reference_arrays"].iloc[0]["file"]
    assert CI.holes_path(out, ref).is_file() and CI.read_holes(out, ref).any()
    cells, paired = store_inputs(out, df)
    assert len(paired) == 1
    assert cells[HOLE_COLUMN].notna().all() and (cells["hole_pixels"] > 0).all()
    # the exact images score 0 on the holes against themselves: the column is an error against exact
    assert np.all(cells[HOLE_COLUMN] >= 0)
    no_masks = store_inputs(REPO_ROOT / "no-such-store", pd.DataFrame(df.iloc[:1]))[0]
    assert no_masks[HOLE_COLUMN].isna().all()
