import json

import numpy as np

from naf_bench.eval.recording import TrialRecording, read_channels


def test_recording_round_trips_through_the_mcap_reader(tmp_path):
    from mcap.reader import make_reader

    rec = TrialRecording(joint_names=["a", "b"])
    rec.cloud_points = np.random.default_rng(0).random((50, 3))
    rec.cloud_colors = np.full((50, 3), 128)
    for i in range(5):
        rec.sample(i * 0.1, np.array([0.1 * i, -0.1 * i]), {"object": (np.zeros(3), np.array([1.0, 0, 0, 0]))},
                   np.zeros((1, 3)), ["back"], np.array([2.0]))
    path = tmp_path / "trial.mcap"
    rec.write(path)
    assert read_channels(path) == {"/cloud": 1, "/joint_states": 5, "/tf": 5, "/contacts": 5}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        schemas = {s.name for s in reader.get_summary().schemas.values()}
        assert {"foxglove.FrameTransforms", "foxglove.PointCloud"} <= schemas
        last = [json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/joint_states"])][-1]
    assert last["position"] == [0.4, -0.4] and last["name"] == ["a", "b"]
