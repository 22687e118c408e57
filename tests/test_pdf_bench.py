"""python -m reports.pdf_bench: it measures (prints figures, asserts nothing about speed) and says what is wrong
with its input in one line."""

import pickle
import subprocess
import sys

import pytest

from reports import pdf_bench, plots_agg
from reports.document import Cell, Document, Figure, Section, Table


def _document() -> Document:
    import base64

    import numpy as np
    png = base64.b64encode(plots_agg.encode_png(np.full((30, 40, 4), 200, np.uint8), 100)).decode("ascii")
    return Document("bench", ["intro"], [], [Section("One", [Figure(png, "a figure"),
                                                              Table(["a", "b"], [["x", Cell("1.0", num=True)]], "t")])],
                    "TEST")


@pytest.mark.parametrize("measure", pdf_bench.MEASURES)
def test_one_measure_in_a_fresh_process_prints_its_cpu_and_wall(tmp_path, measure):
    doc = tmp_path / "doc.pkl"
    doc.write_bytes(pickle.dumps(_document()))
    out = subprocess.run([sys.executable, "-m", "reports.pdf_bench", "--one", str(doc), measure],
                         capture_output=True, text=True, check=True).stdout.split()
    cpu, wall = float(out[-2]), float(out[-1])
    assert cpu > 0 and wall > 0


@pytest.mark.parametrize("argv,message", [([], "pdf_bench: give run folders and --repeat >= 1"),
                                          (["--repeat", "0", "x"], "pdf_bench: give run folders and --repeat >= 1")])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert pdf_bench.main(argv) == 2
    assert capsys.readouterr().err.strip() == message


def test_a_folder_that_is_not_a_run_is_one_line_and_exit_2(tmp_path, capsys):
    assert pdf_bench.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pdf_bench: ") and "\n" not in err
