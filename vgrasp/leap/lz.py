"""A fast lz-string ``decompressFromBase64`` (the codec of LeapJS Playback ``.json.lz`` files).

The ``lzstring`` package implements the same algorithm bit by bit in pure Python and needs about
5 s for a 700 kB recording; this version turns the base64 text into one string of bits once and
reads each code with a single slice, about 10× faster, with the same output (tested against
``lzstring`` on random text). Unlike ``lzstring`` it tells a truncated stream (no end marker) and
characters outside the base64 alphabet apart from other damage, so readers can say what is wrong.

Algorithm: Pieroxy's lz-string (MIT), ``_decompress(length, 32, getBaseValue)``. Bits are taken
from each 6-bit character most significant first; a code of ``n`` bits is assembled least
significant bit first.
"""
from __future__ import annotations

import re

_ALPHABET = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/"
#: Each base64 character as its six bits in reading order. lz-string maps the pad "=" to 64,
#: whose low six bits are all zero.
_BITS = {c: format(i, "06b") for i, c in enumerate(_ALPHABET)}
_BITS["="] = "000000"
_NOT_BASE64 = re.compile(r"[^A-Za-z0-9+/=]")
_SURROGATE = re.compile("[\ud800-\udfff]")


class LZStringError(ValueError):
    """The text is not a complete lz-string base64 stream. ``kind`` is "alphabet", "truncated" or "corrupt"."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def decompress_from_base64(text: str) -> str:
    """Decode lz-string ``compressToBase64`` output.

    Parameters
    ----------
    text : str
        The base64 text; ASCII whitespace (line breaks) is ignored.

    Returns
    -------
    str
        The decompressed text (UTF-16 surrogate pairs joined).

    Raises
    ------
    LZStringError
        For a character outside the base64 alphabet, a stream that ends before its end marker
        (truncated), or a code that refers to no dictionary entry (corrupt).
    """
    text = "".join(text.split())
    if not text:
        raise LZStringError("truncated", "empty lz-string stream")
    bad = _NOT_BASE64.search(text)
    if bad:
        raise LZStringError(
            "alphabet", f"character {bad.group()!r} at offset {bad.start()} is not lz-string base64"
        )
    bits = "".join([_BITS[c] for c in text])
    nbits = len(bits)
    pos = 0

    def read(n: int) -> int:
        nonlocal pos
        end = pos + n
        if end > nbits:
            raise LZStringError("truncated", "lz-string stream ends before its end marker (truncated)")
        v = int(bits[pos:end][::-1], 2)
        pos = end
        return v

    first = read(2)
    if first == 0:
        c = chr(read(8))
    elif first == 1:
        c = chr(read(16))
    elif first == 2:
        return ""
    else:
        raise LZStringError("corrupt", f"lz-string stream starts with an invalid code {first}")
    dictionary: list[str] = ["", "", "", c]
    append = dictionary.append
    w = c
    out = [c]
    push = out.append
    enlarge_in = 4
    num_bits = 3
    rbits = bits[::-1]  # a code of n bits at pos is rbits[nbits - pos - n : nbits - pos], read as binary
    while True:
        end = pos + num_bits
        if end > nbits:
            raise LZStringError("truncated", "lz-string stream ends before its end marker (truncated)")
        code = int(rbits[nbits - end : nbits - pos], 2)
        pos = end
        if code == 0 or code == 1:
            append(chr(read(8 if code == 0 else 16)))
            code = len(dictionary) - 1
            enlarge_in -= 1
            if enlarge_in == 0:
                enlarge_in = 1 << num_bits
                num_bits += 1
        elif code == 2:
            break
        size = len(dictionary)
        if code < size:
            entry = dictionary[code]
        elif code == size:
            entry = w + w[0]
        else:
            raise LZStringError("corrupt", f"lz-string code {code} refers to no entry (dictionary has {size})")
        push(entry)
        append(w + entry[0])
        enlarge_in -= 1
        w = entry
        if enlarge_in == 0:
            enlarge_in = 1 << num_bits
            num_bits += 1
    result = "".join(out)
    if _SURROGATE.search(result):
        result = result.encode("utf-16-le", "surrogatepass").decode("utf-16-le", "replace")
    return result
