"""Fast, exact parsing of the MOTION block of a BVH file: whitespace-separated decimal numbers.

A BVH body is hundreds of thousands of short numbers; reading them one by one in Python (or with
``np.loadtxt``) is the slowest step of loading a dance. This module reads them all at once with
numpy array operations and gives, for every number, exactly the double that ``float()`` gives.

Accepted grammar, token by token (tokens are separated by runs of space, tab, CR or LF)::

    token    = [sign] mantissa [exponent]
    sign     = "+" | "-"
    mantissa = digits | digits "." | digits "." digits | "." digits
    exponent = ("e" | "E") [sign] digits
    digits   = one or more of 0-9

Anything else is refused with :class:`InvalidNumber` naming the first bad token: ``nan``,
``inf``, ``1e``, ``--1``, ``1.2.3``, ``.``, ``-``, ``1-2``, ``0x10``, ``1_000``, letters,
non-ASCII bytes, NUL or other control bytes.

Why the result is exact: a token is read as an integer mantissa M (its digits without the dot)
and a decimal exponent k (the exponent minus the number of fraction digits). When M < 2**53 and
|k| <= 22, both M and 10**|k| are exactly representable doubles, and one IEEE multiplication
(M * 10**k) or division (M / 10**-k) rounds the exact product or quotient correctly -- which is
the correctly rounded value of the decimal, the double ``float()`` returns. The sign is applied
inside that same operation (dividing by -10**j), so "-0" and "-0.0" give -0.0. Tokens outside
that range (more than 16 mantissa bytes, a 53-bit overflow, large exponents, tokens over 16 bytes)
are read by Python's ``float()`` one at a time: correct always, fast when rare.

How it is vectorised (per chunk of at most 768 KiB; numpy throughout, no Python loop over tokens):

1. classify bytes with comparisons; token starts are where whitespace turns into non-whitespace;
2. pack each class (non-whitespace, digit, dot, e/E, sign) into bit masks, and for every token
   take the 16-bit windows of these masks that start at its first byte: grammar checks then are
   a few bit operations per token (e.g. "at most one dot" is ``P & (P - 1) == 0``);
3. gather the 8 bytes that end where the mantissa ends as one little-endian uint64, squeeze the
   dot out with a shift, mask to the digits and turn 8 ASCII digits into an integer with three
   SWAR multiply-shift steps; mantissas of 9 to 16 bytes take a second 8-byte window;
4. exponents (if the chunk has any) are read the same way from the 8 bytes ending the token.

Memory: besides the result, about 22 bytes of scratch per byte of a chunk (some 17 MB for a
768 KiB chunk of typical BVH data), whatever the size of the data. The scratch is kept per thread
between calls, up to 24 MB: freshly allocated memory costs a page fault per 4 KiB, which would
otherwise be a large share of the run time.
"""

from __future__ import annotations

import re
import threading

import numpy as np

__all__ = ["InvalidNumber", "parse_numbers"]

_U8 = np.uint8
_U32 = np.uint32
_U64 = np.uint64
_IP = np.intp
_F64 = np.float64
_FRONT = 16  # padding (spaces) before a chunk: windows that end early in it read these
_BACK = 48  # padding after a chunk: mask and word gathers read up to 32 bytes past a token
_CHUNK = 768 << 10  # bytes per chunk at most: bounds the scratch memory, keeps it in cache
_TWO53 = 1 << 53
_KEEP = 24 << 20  # scratch bytes kept per thread between calls
_SCRATCH_PER_BYTE = 28  # scratch bytes a chunk needs per byte of it, for typical BVH data

_TOKEN_RE = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_WS_RE = re.compile(rb"[ \t\r\n]")
_NUMBER_BYTES = b"0123456789.+-eE"


class InvalidNumber(Exception):
    """A token that is not a decimal number, so the caller can say where the data went wrong.

    offset: byte offset of the token's first byte in the data; token: the bytes of the token.
    """

    offset: int
    token: bytes

    def __init__(self, offset: int, token: bytes) -> None:
        super().__init__(offset, token)
        self.offset = offset
        self.token = token

    def __str__(self) -> str:
        return f"not a decimal number at byte offset {self.offset}: {self.token!r}"


def parse_numbers(data: bytes) -> np.ndarray:
    """All numbers in data, in order, as a 1-D float64 array (each bit-for-bit ``float(token)``).

    Raises InvalidNumber for the first token that does not follow the module's grammar.
    Empty or whitespace-only data gives an empty array.
    """
    if not isinstance(data, (bytes, bytearray)):
        data = bytes(data)
    n = len(data)
    wk = _WORK
    wk.reserve(min(n, _CHUNK))
    out = _Output(n)
    lo = 0
    step = -(-n // -(-n // _CHUNK)) if n else 0  # equal chunks of at most _CHUNK bytes
    try:
        while lo < n:
            lo = _next_chunk(wk, data, lo, step, out)
    finally:
        wk.trim()
    return out.result()


def _next_chunk(wk: _Work, data: bytes, lo: int, step: int, out: _Output) -> int:
    """Read the chunk that starts at data[lo]; return where the next one starts."""
    n = len(data)
    hi = lo + step
    if hi >= n:
        hi = n
    else:  # end the chunk at whitespace, so that no token is cut in two
        m = _WS_RE.search(data, hi)
        hi = n if m is None else m.start()
    size = hi - lo
    L = -(-(size + _FRONT + _BACK) // 16) * 16
    a = wk.get("a", L, _U8)
    a[:_FRONT] = 32
    a[_FRONT:_FRONT + size] = np.frombuffer(data, _U8, size, lo)
    a[_FRONT + size:] = 32
    has_e = data.find(b"e", lo, hi) >= 0 or data.find(b"E", lo, hi) >= 0
    has_plus = data.find(b"+", lo, hi) >= 0
    out.single = lo == 0 and hi == n
    _parse_chunk(wk, a, lo - _FRONT, has_e, has_plus, out)
    return hi


class _Output:
    """The result array, filled chunk by chunk without copying: one allocation for one chunk;
    for several, room for a guess that grows (realloc) when short and shrinks at the end."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.single = False  # set while the chunk being read is all of the data
        self.array: np.ndarray | None = None
        self.done = 0

    def take(self, count: int) -> np.ndarray:
        if self.array is None:
            if self.single:
                self.array = np.empty(count, _F64)
                self.done = count
                return self.array
            self.array = np.empty(max(self.n // 4, 2 * count), _F64)
        need = self.done + count
        if need > self.array.size:  # only views made here exist, and they are gone by now
            self.array.resize((max(need, 2 * self.array.size),), refcheck=False)
        view = self.array[self.done:need]
        self.done = need
        return view

    def result(self) -> np.ndarray:
        if self.array is None:
            return np.empty(0, _F64)
        if self.done != self.array.size:
            self.array.resize((self.done,), refcheck=False)
        return self.array


def _tables():
    m64 = (1 << 64) - 1
    nib = 0x0F0F0F0F0F0F0F0F
    nib128 = nib | (nib << 64)

    def top(count, width):  # nibble mask of the top `count` bytes of a `width`-byte word
        whole = (1 << (8 * width)) - 1
        return (whole << (8 * (width - count))) & whole & nib128 if count <= width else 0

    # Dot removal in a window that ends where the mantissa ends. c = 1 + digits after the dot
    # (0: no dot); the dot is byte `width - c`; the bytes above it stay, those below move up one.
    # (c = 9: the dot is the byte just before the window, which then holds 8 fraction digits)
    sel8 = [m64] + [(m64 << (8 * (9 - c))) & m64 for c in range(1, 9)] + [m64] + [0] * 23
    keep8 = [top(min(count, 8), 8) if count <= 9 else 0 for count in range(33)]  # 9: see _wide
    m128 = (1 << 128) - 1
    sel16 = [m128] + [(m128 << (8 * (17 - c))) & m128 for c in range(1, 17)] + [0] * 16
    keep16 = [top(count, 16) for count in range(33)]
    lo16 = [x & m64 for x in sel16 + keep16]
    hi16 = [x >> 64 for x in sel16 + keep16]
    # divisor, indexed by c + 17 * negative: +-10**(c - 1), c as above
    p10c = [1.0] + [10.0 ** (c - 1) for c in range(1, 17)]
    p10c = p10c + [-x for x in p10c]
    # decimal exponent k in [-22, 22]: times mul[k + 22], divided by div[k + 22 (+ 45 if < 0)]
    mul = [10.0 ** k if k > 0 else 1.0 for k in range(-22, 23)]
    div = [10.0 ** -k if k < 0 else 1.0 for k in range(-22, 23)]
    div = div + [-x for x in div]
    # from c + 17 * negative, for the exponent path: 22 - fraction digits (+ 45 if negative)
    kb = [22 - max(c - 1, 0) for c in range(17)]
    kd = kb + [x + 45 for x in kb]
    u64 = np.uint64
    return (np.array(sel8, u64), np.array(keep8, u64), np.array(lo16, u64), np.array(hi16, u64),
            np.array(p10c).view(u64), np.array(mul).view(u64), np.array(div).view(u64),
            np.array(kb + kb, np.intp), np.array(kd, np.intp))


_SEL8, _KEEP8, _LO16, _HI16, _P10C, _MUL, _DIV, _KB, _KD = _tables()


class _Work(threading.local):
    """Scratch arrays reused between calls (one set per thread).

    They are cut from one large block: numpy asks the kernel for huge pages for blocks of 4 MiB
    and more, so the first use costs a page fault per 2 MiB instead of one per 4 KiB (which, at
    about 1.5 us each in a VM, would add some 5 ms to a first call). Only the part that is used
    is ever touched, so the memory taken stays what the chunks need.
    """

    def __init__(self) -> None:
        self.bufs: dict[str, np.ndarray] = {}
        self.block: np.ndarray | None = None
        self.used = 0  # bytes of the block handed out
        self.spilled = 0  # bytes that did not fit in the block, allocated on their own

    @property
    def nbytes(self) -> int:
        return (0 if self.block is None else self.block.size) + self.spilled

    def reserve(self, chunk_bytes: int) -> None:
        if self.block is None:
            self.block = np.empty(max(_SCRATCH_PER_BYTE * chunk_bytes, (4 << 20) + 4096), _U8)

    def get(self, name: str, n: int, dtype) -> np.ndarray:
        b = self.bufs.get(name)
        if b is None or b.size < n or b.dtype != dtype:
            count = max(n + (n >> 3), 256)
            size = count * np.dtype(dtype).itemsize
            at = -(-self.used // 64) * 64
            if self.block is not None and at + size <= self.block.size:
                b = self.block[at:at + size].view(dtype)
                self.used = at + size
            else:
                b = np.empty(count, dtype)
                self.spilled += size
            self.bufs[name] = b
        return b[:n]

    def trim(self) -> None:
        """After a call: keep at most _KEEP bytes; if some arrays spilled, make the next block
        big enough for all of them (dense data, e.g. "0 0 0 ...", needs the most)."""
        total = self.used + self.spilled
        if total > _KEEP:
            self.__init__()
        elif self.spilled:
            self.__init__()
            self.block = np.empty(min(total + (total >> 2), _KEEP), _U8)


_WORK = _Work()


def _popcount_swar(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Bits set in each uint32 (for numpy < 2, which has no bitwise_count)."""
    t = x - ((x >> 1) & 0x55555555)
    t = (t & 0x33333333) + ((t >> 2) & 0x33333333)
    t = (t + (t >> 4)) & 0x0F0F0F0F
    t = (t * 0x01010101) >> 24
    np.copyto(out, t, casting="unsafe")
    return out


_popcount = getattr(np, "bitwise_count", _popcount_swar)


def _swar8(v: np.ndarray) -> np.ndarray:
    """In place: eight digit values (0-9), one per byte, most significant in the lowest byte,
    become the number they spell (three multiply-shift steps: pairs, quads, all eight)."""
    np.multiply(v, 2561, out=v)  # 10 * 256 + 1
    np.right_shift(v, 8, out=v)
    np.bitwise_and(v, 0x00FF00FF00FF00FF, out=v)
    np.multiply(v, 6553601, out=v)  # 100 * 65536 + 1
    np.right_shift(v, 16, out=v)
    np.bitwise_and(v, 0x0000FFFF0000FFFF, out=v)
    np.multiply(v, 42949672960001, out=v)  # 10000 * 2**32 + 1
    np.right_shift(v, 32, out=v)
    return v


def _window(wk: _Work, words: np.ndarray, st: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out[i] = the 8 bytes a[st[i]:st[i]+8] as a little-endian uint64 (from two aligned words)."""
    n = st.size
    q = wk.get("wq", n, _IP)
    w1 = wk.get("w1", n, _U64)
    sh = wk.get("wsh", n, _U64)
    np.right_shift(st, 3, out=q)
    np.take(words, q, out=out, mode="clip")
    np.add(q, 1, out=q)
    np.take(words, q, out=w1, mode="clip")
    np.bitwise_and(st.view(_U64), 7, out=sh)  # st >= 0: same bits, and no casting loop
    np.left_shift(sh, 3, out=sh)
    np.right_shift(out, sh, out=out)
    np.subtract(64, sh, out=sh)  # a shift by 64 gives 0 in numpy, as needed when st % 8 == 0
    np.left_shift(w1, sh, out=w1)
    np.bitwise_or(out, w1, out=out)
    return out


def _lane(wk: _Work, name: str, mask: np.ndarray, G: int) -> np.ndarray:
    """For each 16-byte group g of the chunk, the mask bits of bytes 16g .. 16g+31 (a uint32)."""
    packed = np.packbits(mask, bitorder="little")
    lane = wk.get(name, G - 1, _U32)
    np.copyto(lane, np.ndarray((G - 1,), "<u4", packed, 0, (2,)))
    return lane


def _gather(wk: _Work, name: str, src: np.ndarray, idx: np.ndarray) -> np.ndarray:
    return np.take(src, idx, out=wk.get(name, idx.size, src.dtype), mode="clip")


def _parse_chunk(wk: _Work, a: np.ndarray, base: int, has_e: bool, has_plus: bool,
                 out: _Output) -> None:
    """The numbers of one padded chunk `a` (data offset of a[0]: base), appended to out."""
    L = a.size
    G = L >> 4
    ws = wk.get("ws", L, np.bool_)
    tb = wk.get("tb", L, np.bool_)
    u8t = wk.get("u8t", L, _U8)
    np.less_equal(a, 32, out=ws)
    # Bytes below 32 other than tab, LF, CR are not separators but (invalid) token bytes.
    np.subtract(a, 14, out=u8t)
    ctl = u8t.min() < 18
    if not ctl:
        np.subtract(a, 11, out=u8t)
        ctl = u8t.min() < 2 or a.min() < 9
    if ctl:
        np.equal(a, 32, out=ws)
        for ch in (9, 10, 13):
            np.equal(a, ch, out=tb)
            np.logical_or(ws, tb, out=ws)
    # token starts. Two never touch, so each nonzero uint16 of the start mask holds one: half
    # as many elements to search (1 or 256 then tells which of the two bytes it is).
    tb[0] = False
    np.greater(ws[:-1], ws[1:], out=tb[1:])
    pairs = tb.view(np.uint16)
    found = wk.get("pair", L >> 1, np.bool_)
    np.not_equal(pairs, 0, out=found)
    s = np.flatnonzero(found)
    T = s.size
    if T == 0:
        return
    which = np.take(pairs, s, out=wk.get("which", T, np.uint16), mode="clip")
    np.right_shift(which, 8, out=which)
    np.left_shift(s, 1, out=s)
    np.add(s, which, out=s, casting="unsafe")

    # class masks: non-whitespace (NW), digit (D), dot (P), e/E (E), sign (S; '-' only if the
    # chunk has no '+', which then also tells the sign of each token)
    lNW = _lane(wk, "lNW", ws, G)
    np.invert(lNW, out=lNW)
    np.subtract(a, 48, out=u8t)
    np.less(u8t, 10, out=tb)
    lD = _lane(wk, "lD", tb, G)
    np.equal(a, 46, out=tb)
    lP = _lane(wk, "lP", tb, G)
    if has_e:
        np.bitwise_or(a, 32, out=u8t)
        np.equal(u8t, 101, out=tb)
        lE = _lane(wk, "lE", tb, G)
    if has_plus:
        np.subtract(a, 43, out=u8t)
        np.bitwise_and(u8t, 253, out=u8t)
        np.equal(u8t, 0, out=tb)
    else:
        np.equal(a, 45, out=tb)
    lS = _lane(wk, "lS", tb, G)

    # per token: bit j of a mask is byte s + j
    gi = wk.get("i0", T, _IP)
    np.right_shift(s, 4, out=gi)
    r = wk.get("r", T, _U32)
    np.bitwise_and(s, 15, out=r, casting="unsafe")

    def plane(name: str, lane: np.ndarray) -> np.ndarray:
        x = wk.get(name, T, _U32)
        np.take(lane, gi, out=x, mode="clip")
        np.right_shift(x, r, out=x)
        return x

    full = plane("full", lNW)
    D = plane("D", lD)
    P = plane("P", lP)
    S = plane("S", lS)
    E = plane("E", lE) if has_e else None
    t1 = r
    np.add(full, 1, out=t1)
    np.invert(t1, out=t1)
    np.bitwise_and(full, t1, out=full)  # the token's own bytes: the run of ones from bit 0
    long_ = None
    if full.max() > 0xFFFF:  # over 16 bytes: placeholders "0" here, read one by one at the end
        long_ = np.flatnonzero(full > 0xFFFF)
        full[long_] = 1
        D[long_] = 1
        for x in (P, S, E):
            if x is not None:
                x[long_] = 0
    np.bitwise_and(D, full, out=D)
    np.bitwise_and(P, full, out=P)
    np.bitwise_and(S, full, out=S)

    # grammar: every bit of `bad` is a broken rule
    bad = wk.get("bad", T, _U32)
    Pm1 = wk.get("Pm1", T, _U32)
    np.bitwise_or(D, P, out=bad)
    np.bitwise_or(bad, S, out=bad)
    np.subtract(P, 1, out=Pm1)
    np.bitwise_and(P, Pm1, out=t1)  # a second dot
    if E is not None:
        np.bitwise_and(E, full, out=E)
        np.bitwise_or(bad, E, out=bad)
        np.bitwise_xor(bad, full, out=bad)  # a byte of no class
        np.bitwise_or(bad, t1, out=bad)
        Mr = wk.get("Mr", T, _U32)  # the mantissa's bytes: those before the e
        np.subtract(E, 1, out=Mr)
        np.bitwise_and(E, Mr, out=t1)  # a second e
        np.bitwise_or(bad, t1, out=bad)
        np.bitwise_and(Mr, full, out=Mr)
        np.invert(Mr, out=t1)
        np.bitwise_and(t1, P, out=t1)  # a dot in the exponent
        np.bitwise_or(bad, t1, out=bad)
        np.left_shift(E, 1, out=t1)
        np.bitwise_or(t1, 1, out=t1)
        np.invert(t1, out=t1)
        np.bitwise_and(t1, S, out=t1)  # a sign neither first nor right after the e
        np.bitwise_or(bad, t1, out=bad)
        md = wk.get("md", T, _U32)
        np.bitwise_and(D, Mr, out=md)
        xd = wk.get("xd", T, _U32)  # exponent digits
        np.bitwise_or(Mr, E, out=xd)
        np.invert(xd, out=xd)
        np.bitwise_and(xd, D, out=xd)
    else:
        xd = None
        np.bitwise_xor(bad, full, out=bad)
        np.bitwise_or(bad, t1, out=bad)
        np.bitwise_and(S, 0xFFFFFFFE, out=t1)
        np.bitwise_or(bad, t1, out=bad)
        Mr = full
        md = D
    # also: the mantissa needs a digit, and an e needs digits after it (xd != 0 implies E != 0)
    if bad.any() or not md.all() or (E is not None and np.count_nonzero(E) != np.count_nonzero(xd)):
        _raise_first(a, base, s, long_, bad, md, E, xd)

    # mantissa: the 8 bytes that end where it ends, dot squeezed out, masked to its digits
    c = wk.get("c", T, _IP)  # 1 + digits after the dot; 0 without a dot
    nm = wk.get("nm", T, _IP)  # mantissa digits
    mst = wk.get("mst", T, _IP)  # where the window starts
    np.invert(Pm1, out=t1)
    np.bitwise_and(t1, Mr, out=t1)
    _popcount(t1, out=c)
    _popcount(md, out=nm)
    _popcount(Mr, out=mst)
    np.add(mst, s, out=mst)
    np.subtract(mst, 8, out=mst)
    words = a.view(_U64)
    vraw = _window(wk, words, mst, wk.get("vraw", T, _U64))
    mask = wk.get("u0", T, _U64)
    v = wk.get("v", T, _U64)
    vs = wk.get("u1", T, _U64)
    np.left_shift(vraw, 8, out=vs)
    np.bitwise_xor(vraw, vs, out=v)
    np.bitwise_and(v, np.take(_SEL8, c, out=mask, mode="clip"), out=v)
    np.bitwise_xor(v, vs, out=v)
    np.bitwise_and(v, np.take(_KEEP8, nm, out=mask, mode="clip"), out=v)
    mant = _swar8(v)
    slow = [] if long_ is None else [long_]
    if nm.max() >= 8:
        _wide(wk, a, words, c, nm, mst, vraw, mant, slow)
    fm = vs.view(_F64)
    np.copyto(fm, mant.view(np.int64), casting="unsafe")
    di = gi  # c + 17 * negative
    if has_plus:
        neg = wk.get("neg", T, _U8)
        np.take(a, s, out=neg, mode="clip")
        np.equal(neg, 45, out=tb[:T])
        np.multiply(tb[:T], 17, out=di, dtype=_IP)
    else:
        np.bitwise_and(S, 1, out=di, casting="unsafe")
        np.multiply(di, 17, out=di)
    np.add(di, c, out=di)
    f = out.take(T)
    np.divide(fm, np.take(_P10C, di, out=mask, mode="clip").view(_F64), out=f)
    if E is not None:
        _exponents(wk, words, s, full, xd, E, di, fm, f, slow)
    if slow:
        idx = np.unique(np.concatenate(slow)) if len(slow) > 1 else slow[0]
        if 8 * idx.size > T and not ctl:  # many: bytes.split() splits exactly as above here
            every = a.tobytes().split()
            tokens = [every[i] for i in idx.tolist()]
        else:
            tokens = [_token_at(a, st) for st in np.take(s, idx).tolist()]
        # Only long tokens are unchecked. Made of these bytes, a token is in the grammar
        # exactly when float() takes it (float's extras need letters or '_': inf, nan, 1_0).
        try:
            if b"".join(tokens).translate(None, _NUMBER_BYTES):
                raise ValueError
            f[idx] = np.fromiter(map(float, tokens), _F64, len(tokens))
        except ValueError:
            _raise_first(a, base, s, long_, bad, md, E, xd)


def _wide(wk: _Work, a: np.ndarray, words: np.ndarray, c: np.ndarray, nm: np.ndarray,
          mst: np.ndarray, vraw: np.ndarray, mant: np.ndarray, slow: list) -> None:
    """Mantissas of 9 to 16 bytes (digits and dot): a 16-byte window read as two 8-digit halves.

    A 9-byte mantissa whose first byte is '0' or the dot ("0.0901112") was already read right
    from its last 8 bytes (the zero, or nothing, is what the dot removal shifts in)."""
    cand = wk.get("hd", c.size, np.bool_)
    np.greater_equal(nm, 8, out=cand)
    iw = np.flatnonzero(cand)
    mb = np.take(nm, iw)
    mb += np.take(c, iw) != 0  # bytes: digits and dot
    over = mb > 8
    nine = np.flatnonzero(mb == 9)
    if nine.size:
        first = np.take(a, np.take(mst, np.take(iw, nine)) - 1)
        over[nine[(first == 48) | (first == 46)]] = False
    if not over.all():
        iw = iw[over]
        mb = mb[over]
    if not iw.size:
        return
    k = iw.size
    hi = _gather(wk, "whi", vraw, iw)
    st = _gather(wk, "wst", mst, iw)
    st -= 8
    lo = _window(wk, words, st, wk.get("wlo", k, _U64))
    ci = _gather(wk, "wci", c, iw)
    ki = _gather(wk, "wki", nm, iw)
    ki += 33
    hs = wk.get("whs", k, _U64)
    t = wk.get("wt", k, _U64)
    np.left_shift(hi, 8, out=hs)  # the 16 bytes shifted up by one byte
    np.right_shift(lo, 56, out=t)
    np.bitwise_or(hs, t, out=hs)
    np.bitwise_xor(hi, hs, out=hi)
    np.bitwise_and(hi, np.take(_HI16, ci, out=t, mode="clip"), out=hi)
    np.bitwise_xor(hi, hs, out=hi)
    np.bitwise_and(hi, np.take(_HI16, ki, out=t, mode="clip"), out=hi)
    np.left_shift(lo, 8, out=hs)
    np.bitwise_xor(lo, hs, out=lo)
    np.bitwise_and(lo, np.take(_LO16, ci, out=t, mode="clip"), out=lo)
    np.bitwise_xor(lo, hs, out=lo)
    np.bitwise_and(lo, np.take(_LO16, ki, out=t, mode="clip"), out=lo)
    _swar8(lo)
    _swar8(hi)
    np.multiply(lo, 100000000, out=lo)
    np.add(lo, hi, out=lo)
    mant[iw] = lo
    over = lo >= _TWO53
    over |= mb > 16
    if over.any():
        slow.append(iw[over])


def _exponents(wk: _Work, words: np.ndarray, s: np.ndarray, full: np.ndarray, xd: np.ndarray,
               E: np.ndarray, di: np.ndarray, fm: np.ndarray, f: np.ndarray, slow: list) -> None:
    """Tokens with an exponent: value = M * 10**k or M / 10**-k, k = exponent - fraction digits."""
    has = wk.get("ehas", E.size, np.bool_)
    np.not_equal(E, 0, out=has)
    ie = np.flatnonzero(has)
    if not ie.size:
        return
    k = ie.size
    ne = _popcount(_gather(wk, "exd", xd, ie), out=wk.get("ene", k, _IP))
    end = _popcount(_gather(wk, "efull", full, ie), out=wk.get("eend", k, _IP))
    np.add(end, _gather(wk, "es", s, ie), out=end)
    np.subtract(end, 8, out=end)
    ve = _window(wk, words, end, wk.get("eve", k, _U64))  # the 8 bytes ending the token
    x = wk.get("ex", k, _U64)
    np.bitwise_and(ve, np.take(_KEEP8, ne, out=x, mode="clip"), out=x)
    _swar8(x)
    ex = x.view(np.int64)
    sh = wk.get("esh", k, _U64)  # the byte before the exponent digits: '-', '+' or the e
    np.subtract(7, ne, out=sh, casting="unsafe")
    np.left_shift(sh, 3, out=sh)
    np.right_shift(ve, sh, out=ve)
    np.bitwise_and(ve, 0xFF, out=ve)
    neg = wk.get("eneg", k, np.bool_)
    np.equal(ve, 45, out=neg)
    np.negative(ex, out=ex, where=neg)
    dk = _gather(wk, "edi", di, ie)
    kb = np.take(_KB, dk, out=wk.get("ekb", k, _IP), mode="clip")
    np.take(_KD, dk, out=dk, mode="clip")
    np.add(kb, ex, out=kb)
    np.add(dk, ex, out=dk)
    if ne.max() > 7 or kb.min() < 0 or kb.max() > 44:  # outside the exact range: float()
        slow.append(ie[(ne > 7) | (kb < 0) | (kb > 44)])
        np.clip(kb, 0, 44, out=kb)
        np.clip(dk, 0, 89, out=dk)
    val = _gather(wk, "eval", fm, ie)
    t = wk.get("et", k, _U64)
    np.multiply(val, np.take(_MUL, kb, out=t, mode="clip").view(_F64), out=val)
    np.divide(val, np.take(_DIV, dk, out=t, mode="clip").view(_F64), out=val)
    f[ie] = val


def _token_at(a: np.ndarray, st: int) -> bytes:
    """The token that starts at a[st] (a ends in padding whitespace; re reads `a` in place)."""
    return a[st:_WS_RE.search(a, st).start()].tobytes()


def _raise_first(a: np.ndarray, base: int, s: np.ndarray, long_: np.ndarray | None,
                 bad: np.ndarray, md: np.ndarray, E: np.ndarray | None,
                 xd: np.ndarray | None) -> None:
    """Raise InvalidNumber for the chunk's first invalid token (the fast checks found one)."""
    invalid = (bad != 0) | (md == 0)
    if E is not None:
        invalid |= (E != 0) & (xd == 0)
    if long_ is not None:  # their placeholders passed the checks above; match them here
        for i in long_.tolist():
            if _TOKEN_RE.fullmatch(_token_at(a, int(s[i]))) is None:
                invalid[i] = True
    i = int(np.argmax(invalid))
    st = int(s[i])
    raise InvalidNumber(base + st, _token_at(a, st))
