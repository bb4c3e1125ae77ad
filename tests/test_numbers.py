"""Tests of clonemotion.motion.numbers: the vectorised reader of BVH frame numbers.

What they protect: every number comes out bit-for-bit as Python's float() reads it (so motion data
is the same whichever reader loaded it), every token outside the grammar is refused at the right
byte offset (so a BVH error message can name the line), and the cases where a vectorised reader
typically goes wrong -- alignment of tokens to 8-byte words, long mantissas, big exponents,
negative zero, chunk boundaries -- are read correctly.
"""

from __future__ import annotations

import re
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from clonemotion.motion import numbers
from clonemotion.motion.numbers import InvalidNumber, parse_numbers

# ---------------------------------------------------------------------------------------------
# an independent reference: split on the four separators, match the grammar, call float()

_GRAMMAR = re.compile(rb"[+-]?(?:[0-9]+|[0-9]+\.|[0-9]+\.[0-9]+|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_TOKEN = re.compile(rb"[^ \t\r\n]+")


def reference(data: bytes) -> np.ndarray:
    values = []
    for m in _TOKEN.finditer(data):
        if _GRAMMAR.fullmatch(m.group()) is None:
            raise InvalidNumber(m.start(), m.group())
        values.append(float(m.group()))
    return np.array(values, dtype=np.float64)


def bits(values) -> list[int]:
    """Exact bit patterns (so -0.0 differs from 0.0, and no tolerance hides a rounding error)."""
    return np.asarray(values, dtype=np.float64).view(np.uint64).tolist()


def assert_same_as_float(data: bytes) -> None:
    got = parse_numbers(data)
    assert got.dtype == np.float64 and got.ndim == 1
    assert bits(got) == bits(reference(data))


def assert_invalid(data: bytes, offset: int, token: bytes) -> None:
    with pytest.raises(InvalidNumber) as caught:
        parse_numbers(data)
    assert (caught.value.offset, caught.value.token) == (offset, token)


SEPARATORS = [b" ", b"\t", b"\r\n", b"\n", b"\r", b"  ", b" \t ", b"\r\n\r\n", b"\t\t"]

# ---------------------------------------------------------------------------------------------
# exactness


def test_examples_of_every_mantissa_form_and_sign():
    tokens = [b"0", b"-0", b"+0", b"-0.0", b"-.0", b"-0.", b"-0e5", b"0.0", b"1", b"-1", b"+1",
              b"1.", b"1.5", b".5", b"-.5", b"+.5", b"007", b"-007.500", b"+00.25", b"1e5",
              b"1E5", b"1e+5", b"1e-5", b"-1.5e-3", b"1.e3", b".5e1", b"8.3585", b"-21",
              b"5.1072e-06", b"-5.51765e-07", b"0.000001", b"12345678", b"-12345678",
              b"123456789", b"-0.0901112", b"9007199254740991", b"9007199254740993"]
    data = b" ".join(tokens)
    got = parse_numbers(data)
    assert bits(got) == bits([float(t) for t in tokens])
    assert np.signbit(got[[1, 3, 4, 5, 6]]).all()  # every way of writing negative zero
    assert not np.signbit(got[[0, 2, 7]]).any()


def test_slow_path_tokens():
    """Tokens outside the exact fast range: too many digits, exponents past 10**22, subnormals,
    overflow, tokens longer than 16 bytes, exponents with many digits."""
    tokens = [b"12345678901234567890", b"-98765432109876543210.5", b"1e300", b"-1e300",
              b"1e-320", b"4.9e-324", b"2e-324", b"1e-400", b"1e400", b"-1e400",
              b"1.7976931348623157e308", b"0.30000000000000004", b"1e23", b"-1e-23",
              b"1e22", b"1e-22", b"123456789012345678e-10", b"1e0000000000000005",
              b"0.000000000000000000000000000001", b"00000000000000000000000001.5",
              b"9007199254740993.0", b"-0e400", b"0.1e-330",
              # 16 digits above 2**53: the double of M is already rounded, and rounding once
              # more after scaling gives the wrong neighbour for these
              b"9535509598855081e-7", b"9674453510995965e2", b"-9540937434431741E5"]
    assert_same_as_float(b" ".join(tokens))
    assert_same_as_float(b"\n".join(tokens * 3))


@pytest.mark.parametrize("pad", range(17))
def test_every_alignment(pad):
    """Each token at every offset within an 8-byte word and a 16-byte group."""
    tokens = [b"7", b"-21", b"8.3585", b"-179.5840", b"12345678", b"-0.0901112", b"1.5e-06",
              b"-5.51765e-07", b"0.000001", b"123456.78901234", b"-1234567890123456",
              b"1234567.890123456", b"+4.2E+17", b"3.", b".25", b"-0",
              # 9 mantissa bytes: read from the last 8 when the first is '0' or '.'
              b"000100000", b"012345678", b"0.0901112", b"-0.0901112e-3", b".12345678",
              b"-.12345678E2", b"00.123456", b"1.2345678", b"123456789", b"9.8765432e1"]
    for sep in (b" ", b"\r\n"):
        assert_same_as_float(b" " * pad + sep.join(tokens))
        assert_same_as_float(b" " * pad + sep.join(reversed(tokens)) + b" " * pad)


def _formatted(x: float, fmt: str) -> str:
    return repr(x) if fmt == "repr" else fmt % x


finite = st.floats(allow_nan=False, allow_infinity=False)
short = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)
formats = st.sampled_from(["repr", "%.6f", "%g", "%e", "%.17g", "%.4f", "%.3g", "%.10e"])


@st.composite
def written_number(draw) -> bytes:
    x = draw(st.one_of(finite, short, st.integers(-10**6, 10**6).map(float)))
    text = _formatted(x, draw(formats))
    sign = ""
    if text[0] in "+-":
        sign, text = text[0], text[1:]
    elif draw(st.booleans()):
        sign = draw(st.sampled_from(["+", ""]))
    text = "0" * draw(st.integers(0, 3)) + text  # leading zeros
    if "." not in text and "e" not in text and draw(st.booleans()):
        text += "."  # trailing dot
    if draw(st.booleans()):
        text = text.upper()
    return (sign + text).encode()


@given(st.lists(st.tuples(written_number(), st.sampled_from(SEPARATORS)), max_size=200),
       st.sampled_from([b"", b" ", b"\r\n", b"\t  "]))
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_hypothesis_floats_match_float(pairs, lead):
    data = lead + b"".join(token + sep for token, sep in pairs)
    assert_same_as_float(data)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=32), max_size=300))
@settings(max_examples=100, deadline=None)
def test_float32_written_like_bvh_exporters(values):
    """Exporters write float32 channels with %g or %.6f: short tokens, many with exponents."""
    data = "\n".join(("%g" if i % 2 else "%.6f") % v for i, v in enumerate(values)).encode()
    assert_same_as_float(data)


@given(st.integers(0, 2**64 - 1), st.integers(-30, 30), st.booleans())
@settings(max_examples=300, deadline=None)
@example(2**53 + 1, 0, False)
@example(10**16, -16, True)
def test_integer_mantissas_and_exponents(mantissa, exponent, dot):
    """M e k and M with a dot placed inside it: the fast path's limits (2**53, |k| <= 22)."""
    digits = str(mantissa)
    token = digits if not dot else digits[:len(digits) // 2] + "." + digits[len(digits) // 2:]
    data = f"{token} {token}e{exponent} -{token}E{exponent:+d}".encode()
    assert_same_as_float(data)


@given(st.integers(2**53 - 2**20, 10**16 - 1), st.integers(-22, 22))
@settings(max_examples=300, deadline=None)
def test_sixteen_digit_mantissas(mantissa, exponent):
    """Around 2**53 a 16-digit mantissa stops being exact in a double: those go to float()."""
    assert_same_as_float(f"{mantissa}e{exponent} -{mantissa} {mantissa}E+{abs(exponent)}".encode())


@st.composite
def digit_token(draw) -> bytes:
    """Any digit string (zeros likely), the dot anywhere in it, any sign and exponent: aimed at
    the dot removal, the 8- and 16-byte windows and their edges, more than at float formats."""
    digits = draw(st.text("0000123456789", min_size=1, max_size=18))
    where = draw(st.integers(-1, len(digits)))
    mantissa = digits if where < 0 else digits[:where] + "." + digits[where:]
    sign = draw(st.sampled_from(["", "", "-", "+"]))
    exponent = ""
    if draw(st.booleans()):
        exponent = (draw(st.sampled_from("eE")) + draw(st.sampled_from(["", "-", "+"]))
                    + str(draw(st.integers(0, 400))).zfill(draw(st.integers(1, 3))))
    return (sign + mantissa + exponent).encode()


@given(st.lists(st.tuples(digit_token(), st.sampled_from(SEPARATORS)), min_size=1, max_size=80),
       st.integers(0, 15))
@settings(max_examples=400, deadline=None)
def test_digit_strings_with_dot_and_exponent(pairs, pad):
    assert_same_as_float(b" " * pad + b"".join(token + sep for token, sep in pairs))


# ---------------------------------------------------------------------------------------------
# refusal of everything outside the grammar

INVALID = [b"nan", b"NaN", b"inf", b"-inf", b"Infinity", b"1e", b"1E", b"1e+", b"1e-", b"--1",
           b"+-1", b"-+1", b"1.2.3", b"..5", b".", b"-", b"+", b"-.", b"1-2", b"1+2", b"0x10",
           b"1_000", b"1,5", b"abc", b"1a", b"e5", b".e5", b"-e5", b"1e5e5", b"1e5.3", b"1e.5",
           b"1.5e", b"1ee5", b"\xc3\xa9", b"1\xff", b"\x80", b"1\x002", b"\x00", b"\x0b5",
           b"5\x0c", b"\x1b[0m", b"\x7f", b"0123456789012345678x", b"1.5e-06-", b"12345678.9.1",
           b"-0.0901112e", b"e", b"E"]


@pytest.mark.parametrize("token", INVALID)
@pytest.mark.parametrize("before", [b"", b"1 2 ", b"-0.5\r\n3.5e-3\t", b"1e2 +3 ",
                                    b"0.30000000000000004 ", b" " * 13])
def test_invalid_token_is_reported_with_offset(token, before):
    data = before + token + b" 7 8.5 nan"  # a later bad token must not be the one reported
    assert_invalid(data, len(before), token)


def test_first_of_several_bad_tokens_is_reported():
    assert_invalid(b"1 2 x 1e 3", 4, b"x")
    assert_invalid(b"1 2 1e x 3", 4, b"1e")
    assert_invalid(b"0.30000000000000004 0.3000000000000000x4 1e", 20, b"0.3000000000000000x4")
    assert_invalid(b"1 1e 0.3000000000000000x4", 2, b"1e")


@pytest.mark.parametrize("bad", [b"0.3000000000000000x4", b"1.2.3.4.5.6.7.8.9.10",
                                 b"1e5e5e5e5e5e5e5e5", b"1_000_000_000_000_000",
                                 b"-Infinity-Infinity", b"+nan000000000000000",
                                 b"12345678901234567890-", b"--123456789012345678"])
@pytest.mark.parametrize("many", [False, True])
def test_invalid_long_tokens(bad, many):
    """Tokens over 16 bytes are checked apart from the others, one way when they are few and
    another when they are most of the data (as in files written with repr())."""
    before = b" ".join([b"0.30000000000000004", b"-1.2345678901234567e-300"] * (50 if many else 1))
    before += b"\n"
    assert_invalid(before + bad + b" 1 2.5 " + bad, len(before), bad)


def test_invalid_error_carries_offset_and_token():
    with pytest.raises(InvalidNumber) as caught:
        parse_numbers(b"1.0 2.0\r\n3.0 4,0\r\n")
    err = caught.value
    assert err.offset == 13 and err.token == b"4,0"
    assert "13" in str(err) and "4,0" in str(err)
    assert isinstance(err, Exception)


_ALPHABET = st.sampled_from(list(b"0123456789") * 3 + list(b".-+eE \t\r\n") * 2
                            + list(b"xa\x00_,\xff"))


@given(st.lists(_ALPHABET, max_size=120).map(bytes))
@settings(max_examples=1000, deadline=None)
@example(b"1e")
@example(b"1.-")
def test_random_bytes_agree_with_reference(data):
    """Random mixes of number characters: same numbers, or the same first bad token."""
    try:
        expected = reference(data)
    except InvalidNumber as want:
        assert_invalid(data, want.offset, want.token)
    else:
        assert bits(parse_numbers(data)) == bits(expected)


# ---------------------------------------------------------------------------------------------
# edges of the input


@pytest.mark.parametrize("data", [b"", b" ", b"\r\n", b"\t \r\n  \n", b" " * 5000])
def test_empty_or_whitespace_only(data):
    got = parse_numbers(data)
    assert got.shape == (0,) and got.dtype == np.float64


def test_other_control_bytes_are_not_separators():
    """Only space, tab, CR and LF separate tokens; form feed, vertical tab, NUL are refused."""
    assert_invalid(b"1\x0b2", 0, b"1\x0b2")
    assert_invalid(b"1 \x0c 2", 2, b"\x0c")
    assert_invalid(b"1 2\x00", 2, b"2\x00")


def test_bytes_like_inputs():
    data = b"1.5 -2 3e2\r\n"
    for given_data in (bytearray(data), memoryview(data)):
        assert bits(parse_numbers(given_data)) == bits([1.5, -2.0, 300.0])


def test_chunk_boundaries(monkeypatch):
    """Data is read in chunks ending at whitespace: tokens across a boundary, errors in a later
    chunk (offset counted from the start of the data), long tokens, and exponents all survive."""
    tokens = [b"-179.5840", b"0.30000000000000004", b"5.1072e-06", b"7", b"-0", b"1e300",
              b"-0.0901112", b"12345678901234567890"] * 40
    data = b" \r\n".join(tokens)
    for chunk in (7, 16, 33, 100, 1000):
        monkeypatch.setattr(numbers, "_CHUNK", chunk)
        assert_same_as_float(data)
        assert_same_as_float(b"\t".join(tokens[:13]))
        bad = data + b" 1.2.3 5"
        assert_invalid(bad, len(data) + 1, b"1.2.3")


def test_dense_data_in_several_chunks(monkeypatch):
    """One-digit numbers: more numbers per byte than the result array first guesses room for."""
    monkeypatch.setattr(numbers, "_CHUNK", 4096)
    data = b" ".join(b"%d" % (i % 10) for i in range(60_000)) + b"\n-1.5"
    got = parse_numbers(data)
    assert bits(got) == bits([float(i % 10) for i in range(60_000)] + [-1.5])


def test_scratch_memory_kept_between_calls_is_bounded():
    """Scratch arrays are kept for speed, but not without limit: dense data needs more."""
    parse_numbers(b"0 " * 1_500_000)
    assert numbers._WORK.nbytes <= numbers._KEEP


def test_large_input_in_several_chunks():
    rng = np.random.default_rng(7)
    values = rng.normal(0, 100, 400_000)
    text = "\n".join(" ".join(f"{v:.6g}" for v in row) for row in values.reshape(-1, 50))
    data = text.encode()
    assert len(data) > 2 * numbers._CHUNK
    got = parse_numbers(data)
    assert bits(got) == bits([float(t) for t in data.split()])
    assert got.flags.owndata and got.flags.writeable and got.flags.c_contiguous


def test_scratch_reuse_does_not_leak_between_calls():
    """Scratch arrays are kept between calls: a short input after a long one must not see
    the long one's leftovers (and the other way round)."""
    long_data = b" ".join([b"-123.456e-7", b"9.87654321"] * 5000)
    short = b"1 2.5"
    assert bits(parse_numbers(long_data)) == bits(reference(long_data))
    assert bits(parse_numbers(short)) == bits([1.0, 2.5])
    assert bits(parse_numbers(b"3")) == bits([3.0])
    assert bits(parse_numbers(long_data)) == bits(reference(long_data))


def test_threads_parse_at_the_same_time():
    datas = [b" ".join(f"{i * 0.37 - j:.5f}".encode() for i in range(3000)) for j in range(4)]
    expected = [bits(reference(d)) for d in datas]
    failures = []

    def work(k):
        for _ in range(15):
            if bits(parse_numbers(datas[k])) != expected[k]:
                failures.append(k)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures


def test_plus_signs_anywhere_in_the_chunk():
    """A '+' anywhere switches how signs are read; both ways must give the same numbers."""
    base = b"-1.5 2 -3e-2 4E+1 -0"
    assert_same_as_float(base)
    assert_same_as_float(base + b" +5")
    assert_same_as_float(b"+5 " + base.replace(b"E+1", b"E1"))


# ---------------------------------------------------------------------------------------------
# the real corpus


def _motion_body(path) -> bytes:
    data = path.read_bytes()
    at = re.search(rb"^Frame Time[^\n]*\n", data, re.MULTILINE)
    assert at is not None, f"{path.name} has no 'Frame Time' line"
    return data[at.end():]


def test_corpus_files_agree_with_float(corpus):
    files = sorted((corpus / "bvh").glob("*.bvh")) if (corpus / "bvh").is_dir() else []
    if not files:
        pytest.skip(f"no BVH files in {corpus / 'bvh'}")
    for path in files:
        body = _motion_body(path)
        tokens = body.split()
        got = parse_numbers(body)
        assert got.size == len(tokens), path.name
        assert bits(got) == bits([float(t) for t in tokens]), path.name


def test_corpus_crlf_and_exponent_files_present(corpus):
    """The two files the speed target is measured on: one CRLF with short tokens, one with
    many exponents; both must be read exactly."""
    wanted = ["cmu_143_34.bvh", "bandai_dance-short_normal_001.bvh"]
    missing = [name for name in wanted if not (corpus / "bvh" / name).is_file()]
    if missing:
        pytest.skip(f"corpus lacks {', '.join(missing)}")
    for name in wanted:
        body = _motion_body(corpus / "bvh" / name)
        assert bits(parse_numbers(body)) == bits([float(t) for t in body.split()])
