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
