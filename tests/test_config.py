import pytest

from xhap.config import Config, from_dict, load, rng_for
from xhap.errors import ConfigError, XhapError


def test_defaults_are_paper_values():
    c = Config()
    assert (c.link.rho, c.link.sigma_sh_db, c.link.l_div) == (0.95, 4.0, 3)
    assert (c.link.mcs, c.link.code_rate, c.link.packet_bits) == ("qpsk", 0.602, 256)
    assert (c.coverage.fc_ghz, c.coverage.ptx_dbm, c.coverage.noise_floor_dbm) == (1.8, 43.0, -90.0)
    assert c.search.target_plr == 1e-5 and c.search.steps == 10 ** 6


def test_round_trip_toml(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(Config().to_toml())
    assert load(p) == Config()


@pytest.mark.parametrize("raw,key", [
    ({"link": {"rho": 1.0}}, "link.rho"),
    ({"link": {"rho": "a"}}, "link.rho"),
    ({"link": {"fec": {"snr_lo_db": 10.0, "snr_hi_db": 0.0}}}, "link.fec.snr_hi_db"),
    ({"linkk": {}}, "linkk"),
    ({"seed": -1}, "seed"),
    ({"coverage": {"target": 1.0}}, "coverage.target"),
])
def test_validation_names_key(raw, key):
    with pytest.raises(ConfigError) as e:
        from_dict(raw)
    assert e.value.key == key


def test_bad_files(tmp_path):
    with pytest.raises(XhapError):
        load(tmp_path / "missing.toml")
    p = tmp_path / "x.toml"
    p.write_text("[link\n")
    with pytest.raises(XhapError):
        load(p)


def test_replace_dotted_and_rng_streams():
    c = Config().replace(**{"link.rho": 0.5, "seed": 3})
    assert c.link.rho == 0.5 and c.seed == 3
    a = rng_for(1, "x").random(4)
    assert (a == rng_for(1, "x").random(4)).all()
    assert not (a == rng_for(1, "y").random(4)).all()


def test_recipes_expand_under_explicit_keys(tmp_path):
    """train.recipe sets its keys; keys given beside it win; the defaults are the tuned
    recipe; an unknown recipe is one clear error."""
    from xhap.config import RECIPES, TrainConfig, load

    assert all(getattr(TrainConfig(), k) == v for k, v in RECIPES["tuned"].items())
    p = Config().replace(**{"train.recipe": "paper"}).train
    assert all(getattr(p, k) == v for k, v in RECIPES["paper"].items())
    assert (p.lambda_rel, p.output) == (0.5, "absolute")
    q = Config().replace(**{"train.recipe": "paper", "train.lr": 1e-4}).train
    assert q.lr == 1e-4 and q.lambda_rel == 0.5
    f = tmp_path / "c.toml"
    f.write_text('[train]\nrecipe = "paper"\nhorizon = 5\n')
    c = load(f).train
    assert (c.recipe, c.horizon, c.lambda_mse, c.output) == ("paper", 5, 0.5, "absolute")
    back = Config().replace(**{"train.recipe": "paper"}).replace(**{"train.recipe": "tuned"})
    assert back.train == TrainConfig()
    # every recipe states every key any recipe sets: switching never keeps another's value
    assert len({frozenset(r) for r in RECIPES.values()}) == 1
    fast = Config().replace(**{"train.recipe": "fast"}).train
    assert (fast.ema, fast.lr_step) == (0.998, 5)
    assert Config().replace(**{"train.recipe": "fast"}).replace(
        **{"train.recipe": "shipped"}).train.ema == 0.0
    f.write_text('[train]\nrecipe = "fastest"\n')
    with pytest.raises(ConfigError, match="train.recipe"):
        load(f)


@pytest.mark.parametrize("text", ['[train]\ninit = "auto"\n',
                                  '[train]\nrecipe = "paper"\ninit = "scratch"\n'])
def test_a_removed_train_key_is_one_clear_error(tmp_path, text):
    """``train.init`` (the pretrained start) is gone: an old file that sets it is refused with
    one line naming the key and saying why, not as an unknown key."""
    f = tmp_path / "old.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load(f)
    assert e.value.key == "train.init"
    msg = str(e.value)
    assert "\n" not in msg and "removed" in msg and "pretrained start was dropped" in msg
    assert "random weights" in msg
    with pytest.raises(ConfigError, match="removed"):
        Config().replace(**{"train.init": "pretrained"})


def test_component_tables_refuse_what_they_cannot_hold(tmp_path):
    """A key named like the tables' own field is refused (it would vanish), and a table for a
    built-in loss model, which reads [link.loss]'s flat keys, is refused where it is built."""
    from xhap.config import load
    from xhap.link import loss_model

    p = tmp_path / "c.toml"
    p.write_text("[link.loss]\ncomponents = [1]\n")
    with pytest.raises(ConfigError, match="link.loss.components"):
        load(p)
    p.write_text('[link.loss]\nmodel = "gilbert-elliott"\n[link.loss.gilbert-elliott]\n'
                 "p_gb = 0.5\n")
    cfg = load(p)
    assert cfg.link.loss.table("gilbert-elliott") == {"p_gb": 0.5}
    assert load(p).to_toml() == cfg.to_toml() and "[link.loss.gilbert-elliott]" in cfg.to_toml()
    with pytest.raises(ConfigError, match="reads the keys of"):
        loss_model(cfg.link)
    p.write_text('[link.loss.nobody]\nx = 1\n')
    with pytest.raises(ConfigError, match="no loss model is named 'nobody'"):
        loss_model(load(p).link)
