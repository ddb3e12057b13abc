"""Zenoh session settings from one helper: flags, validation, and the config Zenoh actually gets."""

from __future__ import annotations

import argparse
import json

import pytest

from companion import zenoh_config as zc


def parse(argv: list[str]) -> zc.ZenohSettings:
    parser = argparse.ArgumentParser()
    zc.add_zenoh_arguments(parser)
    return zc.settings_from_args(parser.parse_args(argv))


def test_flags_default_to_a_client_of_the_loopback_router_with_multicast_off():
    settings = parse([])
    assert settings == zc.client()
    assert (settings.mode, settings.connect, settings.multicast_scouting) == (
        zc.ZenohMode.CLIENT,
        (zc.DEFAULT_ENDPOINT,),
        False,
    )


def test_peer_flags_listen_dial_and_scout():
    settings = parse(
        [
            "--zenoh-mode",
            "peer",
            "--zenoh-listen",
            "tcp/0.0.0.0:7448",
            "--zenoh",
            "tcp/10.0.0.6:7447",
            "--zenoh",
            "tcp/10.0.0.7:7447",
            "--zenoh-multicast",
            "--zenoh-lease-ms",
            "500",
        ]
    )
    assert settings == zc.peer(
        listen=("tcp/0.0.0.0:7448",),
        connect=("tcp/10.0.0.6:7447", "tcp/10.0.0.7:7447"),
        multicast_scouting=True,
        lease_ms=500,
    )
    assert parse(["--zenoh-mode", "peer"]).connect == ()


def test_the_zenoh_config_carries_every_setting():
    conf = zc.peer(listen=("tcp/127.0.0.1:7450",), connect=("tcp/127.0.0.1:7451",), lease_ms=750).to_config()
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7450"]
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7451"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 750


def test_settings_survive_a_trip_to_a_child_process_as_json():
    settings = zc.router(("tcp/127.0.0.1:7452",), multicast_scouting=True)
    assert zc.ZenohSettings(**json.loads(json.dumps(settings.as_dict()))) == settings


@pytest.mark.parametrize(
    ("kwargs", "setting"),
    [
        ({"mode": "satellite"}, "mode"),
        ({"connect": ("127.0.0.1:7447",)}, "connect"),
        ({"mode": "router", "connect": (), "listen": ()}, "listen"),
        ({"listen": ("tcp/",)}, "listen"),
        ({"lease_ms": 50}, "lease_ms"),
    ],
)
def test_bad_settings_name_the_setting(kwargs, setting):
    with pytest.raises(zc.ZenohConfigError, match=setting):
        zc.ZenohSettings(**kwargs)
