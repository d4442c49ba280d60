from acn_mw.layer1_comm.keys import camera_key, camera_subscriptions, cell_of, parse_sender, perceiver_key


def test_keys_follow_design():
    assert camera_key("acn", "hb", (1, 2), 7) == "acn/acn/hb/1_2/7"
    assert perceiver_key("lab", 3) == "acn/lab/tr/3"
    assert cell_of(-0.1, 250.0, 125.0) == (-1, 2)


def test_subscriptions_cover_the_3x3_block():
    subs = camera_subscriptions("n", "tim", (0, 0))
    assert len(subs) == 9
    assert "acn/n/tim/-1_-1/*" in subs and "acn/n/tim/1_1/*" in subs and "acn/n/tim/0_0/*" in subs


def test_parse_sender():
    assert parse_sender("acn/n/hb/0_0/42") == 42
    assert parse_sender("acn/n/hb/0_0/x") is None
    assert parse_sender("acn/n/hb/0_0/4294967296") is None
