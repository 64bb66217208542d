"""The master's FMI logger never uses the FMU's message as a printf format: '%s', '%n' and friends
in a message (pythonfmu's binary passes string parameters through as the format) are shown as text,
and '%%' (the own runtime's escape) as '%'."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from cosim.fmi import runtime

SCRIPT = textwrap.dedent("""
    import ctypes, sys
    from cosim.fmi import runtime
    got = []
    addr = runtime.call_module().set_log_dispatch(lambda e, s, c, m: got.append(m))
    proto = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                             ctypes.c_char_p)
    log = proto(addr)
    msgs = [b"mode=%s%s%s%s%s%s%s%s", b"%n%n%n%n", b"100%% sure", b"%999999999d", b"%", b""]
    for m in msgs:
        log(None, b"inst", 3, b"logStatusError", m)
    print(repr(got))
""")


@pytest.mark.skipif(runtime.call_module() is None, reason="no C compiler: the ctypes logger is used")
def test_format_directives_in_a_message_are_text():
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, (p.returncode, p.stderr)     # formerly signal 11 on '%s' / '%n'
    got = eval(p.stdout.strip())
    assert got == ["mode=%s%s%s%s%s%s%s%s", "%n%n%n%n", "100% sure", "%999999999d", "%", ""]
