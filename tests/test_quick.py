from workbook import quick


def test_quick_mode_is_read_from_the_environment_at_call_time(monkeypatch):
    monkeypatch.delenv("WORKBOOK_QUICK", raising=False)
    assert quick() is False
    monkeypatch.setenv("WORKBOOK_QUICK", "1")
    assert quick() is True
    monkeypatch.setenv("WORKBOOK_QUICK", "0")
    assert quick() is False
