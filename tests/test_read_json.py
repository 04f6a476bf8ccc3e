"""fsio.read_json: the one JSON reader of users' files and parameter files."""

from __future__ import annotations

import pytest

from funart.errors import ConfigError, InputError
from funart.fsio import read_json


def test_reads_utf8_with_or_without_a_byte_order_mark(tmp_path):
    (tmp_path / "a.json").write_text('{"x": [1, 2]}', encoding="utf-8")
    (tmp_path / "b.json").write_text('{"x": "\u00e9"}', encoding="utf-8-sig")
    assert read_json(tmp_path / "a.json", "a test file") == {"x": [1, 2]}
    assert read_json(tmp_path / "b.json", "a test file") == {"x": "\u00e9"}


def test_missing_and_bad_files_name_the_file_in_the_callers_error(tmp_path):
    with pytest.raises(InputError, match=r"none\.json: missing \(the intrinsics\)"):
        read_json(tmp_path / "none.json", "the intrinsics")
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(InputError, match=r"dir\.json: missing"):
        read_json(tmp_path / "dir.json", "the intrinsics")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"bad\.json: not valid JSON \(Expecting property name"):
        read_json(tmp_path / "bad.json", "fusion coefficients", ConfigError)
    (tmp_path / "latin1.json").write_bytes(b'{"x": "\xe9"}')
    with pytest.raises(InputError, match=r"latin1\.json: not valid JSON"):
        read_json(tmp_path / "latin1.json", "a test file")
