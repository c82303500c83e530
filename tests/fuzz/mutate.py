"""One byte-level mutator for the fuzz tests (hypothesis draws the choices)."""
from hypothesis import strategies as st

OPS = ("flip", "cut", "dup", "insert", "big")


def mutate(data, raw: bytearray, max_ops: int = 8, max_dup: int = 64) -> bytes:
    """Apply 1..max_ops random edits: bit flips, truncation, duplicated runs, inserted
    bytes, and 'big' (a huge little-endian length dropped anywhere)."""
    for _ in range(data.draw(st.integers(1, max_ops))):
        if not raw:
            break
        op = data.draw(st.sampled_from(OPS))
        i = data.draw(st.integers(0, len(raw) - 1))
        if op == "flip":
            raw[i] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "cut":
            del raw[i:]
        elif op == "dup":
            raw[i:i] = raw[i:i + data.draw(st.integers(1, max_dup))]
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=32))
        else:
            raw[i:i + 4] = (0xFFFFFFF0).to_bytes(4, "little")
    return bytes(raw)
