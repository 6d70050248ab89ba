import pytest

from gbnn_mission.errors import InputError
from gbnn_mission.service.config import ServiceConfig

BASE = {"survey": {"file": "s.geojson", "cell_size_m": 4}, "vehicle": {"connect": "tcpout://127.0.0.1:5760"}}


def test_paths_are_relative_to_the_config(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[survey]\nfile = "s.geojson"\ncell_size_m = 4\nobstacles = ["o.geojson"]\n'
                 '[vehicle]\nconnect = "tcpout://127.0.0.1:5760"\n[service]\nstate_dir = "st"\n')
    cfg = ServiceConfig.from_file(f)
    assert cfg.survey.file == tmp_path / "s.geojson"
    assert cfg.survey.obstacles == [tmp_path / "o.geojson"]
    assert cfg.service.state_dir == tmp_path / "st"
    assert cfg.service.host == "127.0.0.1" and cfg.service.loopback and cfg.service.token is None


@pytest.mark.parametrize("patch, words", [
    ({"survey": {"file": "s", "cell_size_m": 0}}, "survey.cell_size_m"),
    ({"survey": {"file": "s", "cell_size_m": 4, "typo": 1}}, "survey.typo"),
    ({"service": {"host": "0.0.0.0"}}, "requires a token"),
    ({"service": {"host": "0.0.0.0", "token": "short"}}, "at least 16"),
    ({"service": {"host": "my.host"}}, "not an IP address"),
    ({"mission": {"depth_m": 3, "altitude_m": 2}}, "not both"),
    ({"mission": {"end": "fly"}}, "mission.end"),
    ({"vehicle": {}}, "vehicle.connect"),
    ({"service": {"tls_key": "k.pem"}}, "tls_cert and service.tls_key together"),
    ({"service": {"allowed_hosts": ["evil.example:80"]}}, "not a host name"),
    ({"service": {"allowed_origins": ["null"]}}, "not an origin"),
    ({"service": {"max_buffer_m": 0}}, "service.max_buffer_m"),
    ({"service": {"max_obstacles": 0}}, "service.max_obstacles"),
])
def test_bad_configs_name_the_key(patch, words):
    with pytest.raises(InputError, match=words):
        ServiceConfig.from_dict({**BASE, **patch})


def test_tls_paths_are_relative_to_the_config_and_make_it_https(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[survey]\nfile = "s.geojson"\ncell_size_m = 4\n[vehicle]\nconnect = "tcpout://127.0.0.1:5760"\n'
                 '[service]\ntls_cert = "tls/cert.pem"\ntls_key = "tls/key.pem"\n'
                 'allowed_hosts = ["Survey-PC.local"]\nallowed_origins = ["HTTPS://Ops.Example:443/"]\n')
    sv = ServiceConfig.from_file(f).service
    assert sv.tls_cert == tmp_path / "tls" / "cert.pem" and sv.tls_key == tmp_path / "tls" / "key.pem"
    assert sv.scheme == "https" and ServiceConfig.from_dict(BASE).service.scheme == "http"
    assert sv.host_names == {"127.0.0.1", "localhost", "::1", "survey-pc.local"}
    assert sv.allowed_origins == ["https://ops.example"]


def test_token_allows_other_addresses():
    cfg = ServiceConfig.from_dict({**BASE, "service": {"host": "0.0.0.0", "token": "x" * 20}})
    assert not cfg.service.loopback


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(InputError, match="no such config"):
        ServiceConfig.from_file(tmp_path / "none.toml")
    f = tmp_path / "bad.toml"
    f.write_text("[survey\n")
    with pytest.raises(InputError, match="not valid TOML"):
        ServiceConfig.from_file(f)


@pytest.mark.parametrize("name", [".", "..", "..."])
def test_a_vehicle_named_like_a_folder_is_refused(tmp_path, name):
    # the name is its state folder's (state_dir/vehicles/NAME): ".." was the fleet's own parent
    data = {"survey": {"file": "s.geojson", "cell_size_m": 5.0},
            "vehicle": [{"connect": "tcpout://127.0.0.1:5760", "name": name},
                        {"connect": "tcpout://127.0.0.1:5770", "name": "b"}]}
    with pytest.raises(InputError, match="names a folder of its own"):
        ServiceConfig.from_dict(data, base=tmp_path)
