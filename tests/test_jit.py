"""The compiled kernels still load where numba cannot write its on-disk cache."""

import numba
import numpy as np

from egocp import _jit


def test_njit_falls_back_to_no_cache_where_no_cache_folder_is_writable(monkeypatch):
    real = numba.njit
    calls = []

    def fake(*args, **options):
        calls.append(options.get("cache"))
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x.py'")
        return real(*args, **options)

    monkeypatch.setattr(_jit.numba, "njit", fake)

    @_jit.njit()
    def f(x):
        return x * 2.0

    assert calls == [True, False] and f(np.float64(2.0)) == 4.0


def test_other_numba_errors_are_not_hidden(monkeypatch):
    def broken(*args, **options):
        raise RuntimeError("something else")

    monkeypatch.setattr(_jit.numba, "njit", broken)
    try:
        _jit.njit()(lambda x: x)
    except RuntimeError as exc:
        assert "something else" in str(exc)
    else:
        raise AssertionError("the error was swallowed")
