"""benchmarks/bench_runner.py writes its measured ratios into a marked block of a markdown file."""

import pytest

from benchmarks import bench_runner as br

SIDES = "# Performance\n\nbefore the table\n\n{block}\n\nafter the table\n"


def test_replace_table_keeps_the_text_around_the_markers():
    text = SIDES.format(block=f"{br.TABLE_BEGIN}\nold table\n{br.TABLE_END}")
    out = br.replace_table(text, "| new |")
    assert out == SIDES.format(block=f"{br.TABLE_BEGIN}\n| new |\n{br.TABLE_END}")
    assert br.replace_table(out, "| new |") == out  # idempotent


@pytest.mark.parametrize("text", ["no markers", f"{br.TABLE_BEGIN} only", f"{br.TABLE_END}{br.TABLE_BEGIN}"])
def test_replace_table_refuses_a_file_without_one_marked_block(text):
    with pytest.raises(ValueError, match="bench_runner:begin"):
        br.replace_table(text, "| new |")


def test_write_table_refused_before_anything_is_measured(tmp_path, capsys):
    page = tmp_path / "performance.md"
    page.write_text("no markers here\n")
    with pytest.raises(SystemExit) as exc:
        br.main(["--write-table", str(page), "--reps", "1"])
    assert exc.value.code == 2
    assert "--write-table" in capsys.readouterr().err
    assert page.read_text() == "no markers here\n"


@pytest.mark.slow
def test_write_table_with_a_tiny_run(tmp_path):
    page = tmp_path / "performance.md"
    page.write_text(SIDES.format(block=f"{br.TABLE_BEGIN}\nstale\n{br.TABLE_END}"))
    argv = ["--write-table", str(page), "--reps", "1", "--followers", "0", "1"]
    assert br.main([*argv, "--duration", "0.2", "--formation-duration", "0.2"]) == 0
    text = page.read_text()
    assert text.startswith("# Performance\n\nbefore the table\n\n") and text.endswith("\n\nafter the table\n")
    block = text.split(br.TABLE_BEGIN)[1].split(br.TABLE_END)[0]
    assert "stale" not in block and "commit " in block and "Measured 20" in block
    assert "| swarm (0.2 s), N = | 1 | 2 |" in block
    rows = {line.split("|")[1].strip(): line for line in block.splitlines() if line.startswith("|")}
    for key in ("jsbsim: x raw JSBSim", "twin: x raw JSBSim", "jsbsim: us per member-step"):
        cells = [c.strip() for c in rows[key].split("|")[2:-1]]
        assert len(cells) == 2 and all(float(c.split()[0]) > 0 for c in cells)
    formation = next(v for k, v in rows.items() if k.startswith("DI + MPC"))
    us, ratio, rtf = (c.strip() for c in formation.split("|")[2:-1])
    assert float(us) > 0 and float(rtf) > 0 and "(" in ratio
