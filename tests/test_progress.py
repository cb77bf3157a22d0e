"""Progress (infra/progress.py): the ETA's arithmetic, the plain lines a log
gets, the redrawn bar a terminal gets, and what `run` prints."""

import io

import pytest

from infra.progress import Progress, eta_seconds, format_duration


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_eta_is_the_time_left_at_the_measured_rate():
    assert eta_seconds(3, 10, 6.0) == pytest.approx(14.0)  # 2 s a step, 7 steps left
    # 5 steps recorded before cost nothing: the rate is 1 step in 6 s, not 6 steps in 6 s
    assert eta_seconds(6, 10, 6.0, free=5) == pytest.approx(24.0)
    assert eta_seconds(5, 10, 6.0, free=5) is None  # nothing measured yet
    assert eta_seconds(0, 10, 0.0) is None
    assert eta_seconds(10, 10, 6.0, free=10) == 0.0  # done
    assert eta_seconds(0.25, 1.0, 2.0) == pytest.approx(6.0)  # a fraction (a truth render)


@pytest.mark.parametrize("seconds, text", [(None, "?"), (float("nan"), "?"), (0.4, "0s"), (59.4, "59s"),
                                           (60, "1m00s"), (185, "3m05s"), (3600 + 7 * 60 + 10, "1h07m")])
def test_durations_read_as_a_person_would_say_them(seconds, text):
    assert format_duration(seconds) == text


def test_a_log_gets_one_plain_line_per_finished_step():
    clock, out = Clock(), io.StringIO()
    p = Progress(4, label="run smoke", stream=out, enabled=False, unit="cells", clock=clock)
    p.update(1, item="fig15: 1 cell(s) done before", free=True)
    clock.t += 5
    p.update(item="running fig15@64 pcf(filter=1)", transient=True)  # a terminal shows it; a log does not
    clock.t += 5
    p.update(2, item="fig15@64 pcf(filter=1)")
    clock.t += 20
    p.update(3, item="fig15@64 pcf(filter=9)")
    p.update(3, item="fig15@64 pcf(filter=9)")  # the same item again: no second line
    clock.t += 2
    p.update(4, item="fig15@64 exact")
    p.close()
    assert out.getvalue().splitlines() == [
        "run smoke 1/4 cells, 0s elapsed, ETA ?: fig15: 1 cell(s) done before",
        "run smoke 2/4 cells, 10s elapsed, ETA 20s: fig15@64 pcf(filter=1)",  # 1 step in 10 s, 2 left
        "run smoke 3/4 cells, 30s elapsed, ETA 15s: fig15@64 pcf(filter=9)",  # 2 steps in 30 s, 1 left
        "run smoke 4/4 cells, 32s elapsed, ETA 0s: fig15@64 exact",
        "run smoke: finished 4/4 cells in 32s",
    ]
    assert "\r" not in out.getvalue()


def test_a_fraction_gets_a_line_per_tenth():
    clock, out = Clock(), io.StringIO()
    p = Progress(1.0, label="truth fig15 4096 spp", stream=out, enabled=False, clock=clock)
    for k in range(1, 41):
        clock.t += 0.5
        p.update(k / 40)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 11 and lines[-1] == "truth fig15 4096 spp: finished in 20s"
    assert lines[0] == "truth fig15 4096 spp 10%, 2s elapsed, ETA 18s"
    assert lines[4] == "truth fig15 4096 spp 50%, 10s elapsed, ETA 10s"


def test_a_terminal_gets_one_redrawn_line_with_bar_eta_and_current_item(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")  # a line is cut to the terminal's width; this test's lines fit in 100
    clock, out = Clock(), io.StringIO()
    p = Progress(4, label="run smoke", stream=out, enabled=True, unit="cells", clock=clock)
    clock.t += 3
    p.update(1, item="fig15@64 exact")
    clock.t += 0.01
    p.update(item="running fig15@64 pcf", transient=True)  # within 0.1 s of the last draw: not redrawn
    clock.t += 1
    p.update(item="running fig15@64 pcf", transient=True)
    p.close()
    text = out.getvalue()
    assert "\n" not in text.rstrip("\n") and text.count("\r") == 3
    draws = [d.rstrip() for d in text.split("\r") if d]
    assert draws[0] == "run smoke [#####               ] 1/4 cells, 3s elapsed, ETA 9s: fig15@64 exact"
    assert draws[1] == "run smoke [#####               ] 1/4 cells, 4s elapsed, ETA 12s: running fig15@64 pcf"


def test_run_prints_progress_lines_to_a_log(tmp_path, monkeypatch, capsys):
    from bench.matrix import load_matrix
    from bench.runner import run_matrix

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    (tmp_path / "m.toml").write_text('name = "m"\n[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\n'
                                     'scenes = ["fig15"]\nimage_sizes = [16]\n[group.methods.exact]\n'
                                     '[group.methods.point_sampling]\npoints = [2, 4]\n')
    matrix = load_matrix(tmp_path / "m.toml")
    run_matrix(matrix, tmp_path / "out")
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("run m")]
    assert [ln.split(",")[0] for ln in lines[-4:-1]] == ["run m 1/3 cells", "run m 2/3 cells", "run m 3/3 cells"]
    assert "ETA" in lines[-2] and "elapsed" in lines[-2] and lines[-2].endswith("point_sampling(points=4)")
    assert lines[-1].startswith("run m: finished 3/3 cells in ")
    run_matrix(matrix, tmp_path / "out")  # all done before: counted at once, no rate to guess from
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("run m")]
    assert lines[0].startswith("run m 3/3 cells, ") and lines[0].endswith(" ETA 0s: fig15: 3 cell(s) done before")
