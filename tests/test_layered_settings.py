"""The one settings order of every command: defaults < --config file < typed flags < --set."""

import pytest

from warpduel.config import layered_settings, replace_from_mapping
from warpduel.errors import WarpduelError
from warpduel.transfer import TransferConfig, apply_overrides


def test_each_layer_wins_over_the_one_below_and_errors_name_their_layer():
    file = {"worlds": 8, "seed": 3, "ppo": {"lr": 1e-4, "epochs": 2}}
    flags = {"worlds": 16, "pool": {"size": 2}}
    cfg = layered_settings(TransferConfig(), apply_overrides, file=file, file_name="my.toml", flags=flags,
                           sets=["ppo.lr=3e-5", "pool.size=4"])
    assert (cfg.worlds, cfg.seed) == (16, 3)  # the flag over the file; the file over the default
    assert (cfg.ppo.lr, cfg.ppo.epochs) == (3e-5, 2)  # --set over the file
    assert cfg.pool.size == 4  # --set over the flag
    assert layered_settings(TransferConfig(), replace_from_mapping) == TransferConfig()
    with pytest.raises(WarpduelError, match="my.toml: unknown key 'wolds'"):
        layered_settings(TransferConfig(), apply_overrides, file={"wolds": 8}, file_name="my.toml")
    with pytest.raises(WarpduelError, match="--set.ppo: lr must be a number"):
        layered_settings(TransferConfig(), apply_overrides, sets=["ppo.lr='fast'"])
