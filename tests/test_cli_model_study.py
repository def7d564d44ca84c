"""``antid model`` and ``antid study`` end to end."""
import json

import numpy as np

from antid_cli import main


def test_model_json_and_file(capsys, tmp_path, validate_model_document):
    out = tmp_path / "m.json"
    assert main(["model", "dsn34", "--json", "--rate", "100", "-o", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    validate_model_document(doc)
    assert doc["sample_time_s"] == 0.01 and doc["inputs"][0]["selector"] == "/az/rate_cmd"
    assert json.loads(out.read_text()) == doc


def test_model_summary(capsys):
    assert main(["model", "dsn70"]) == 0
    text = capsys.readouterr().out
    assert "/el/rate_cmd -> /el/encoder" in text and "bandwidth" in text and "k_g" in text


def test_study_table_json_plot(capsys, tmp_path):
    png = tmp_path / "s.png"
    assert main(["study", "dsn34", "--parameter", "k_g", "--factors", "0.1,1,10", "--json", "--plot", str(png)]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["factor"] for r in rows] == [0.1, 1, 10] and png.stat().st_size > 1000
    assert main(["study", "dsn34", "--parameter", "J_m", "--factors", "1,10"]) == 0
    assert "bandwidth Hz" in capsys.readouterr().out


def test_errors_exit_2(capsys, tmp_path):
    assert main(["model", "nonexistent"]) == 2
    assert capsys.readouterr().err.startswith("error: nonexistent: no such antenna")
    assert main(["model", "dsn34", "--rate", "2"]) == 2
    assert "sample time" in capsys.readouterr().err
    assert main(["study", "dsn34", "--parameter", "k_g", "--factors", "1,x"]) == 2
    assert "--factors" in capsys.readouterr().err


def test_model_of_two_axes_is_one_2x2_document(capsys, tmp_path, validate_model_document):
    # the coupled loops' rate commands -> encoders, modes with their shapes over the encoders
    # (antid.lti.mode_shapes of the simulator's own loops)
    from antid import coupled_velocity_loops, load_antenna, mode_shapes

    out = tmp_path / "two.json"
    assert main(["model", "dsn34-2axis", "--json", "-o", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    validate_model_document(doc)
    assert [c["selector"] for c in doc["inputs"]] == ["/az/rate_cmd", "/el/rate_cmd"]
    assert [c["integrators"] for c in doc["outputs"]] == [1, 1]
    loops = coupled_velocity_loops(load_antenna("dsn34-2axis"))
    sub = loops[[loops.output_labels.index("az_encoder"), loops.output_labels.index("el_encoder")],
                [loops.input_labels.index("az_rate_cmd"), loops.input_labels.index("el_rate_cmd")]]
    truth = {round(m.frequency_hz, 6): m.shape for m in mode_shapes(sub.A, sub.B, sub.C) if m.frequency_hz < 100.0}
    flexible = [m for m in doc["modes"] if m["kind"] == "flexible"]
    assert len(flexible) == len(truth)
    for m in flexible:
        shape = np.array(m["shape"]["re"]) + 1j * np.array(m["shape"]["im"])
        np.testing.assert_allclose(shape, truth[round(m["frequency_hz"], 6)], atol=1e-9)
