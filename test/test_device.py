"""The training device: auto picks what torch sees; a device that cannot be used is refused."""

import pytest
import torch

from lpo_planner import cli
from lpo_planner.training.common import pick_device


def test_auto_is_the_gpu_when_torch_sees_one_else_the_cpu():
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert pick_device("auto").type == expected
    assert pick_device("cpu") == torch.device("cpu")


@pytest.mark.parametrize("name", ["tpu", "gpu0", ""])
def test_unknown_devices_are_refused(name):
    with pytest.raises(ValueError, match="unknown device"):
        pick_device(name)


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_cuda_without_a_gpu_is_a_clear_error_before_training(tmp_path, capsys):
    with pytest.raises(ValueError, match="sees no CUDA GPU"):
        pick_device("cuda")
    out = tmp_path / "models"
    args = ["train", "--scenario", "panda_orientation", "--data", str(tmp_path), "--out", str(out)]
    assert cli.main([*args, "--device", "cuda", "--recipe", "none"]) == 2
    assert "sees no CUDA GPU" in capsys.readouterr().err
    assert not out.exists()
