"""The attachment rmw_zenoh puts on every sample, query and reply.

rmw_zenoh (``attachment_helpers.cpp``) writes it with Zenoh's serializer
(``zenoh::ext::Serializer``): the sequence number (int64, little endian),
the source timestamp in nanoseconds (int64, little endian), then the 16-byte
GID of the sending entity as a sequence: its length as a LEB128 varint (one
byte, 16) and the bytes. 33 bytes in all; a subscriber drops a sample
without it. A service server answers with the request's attachment.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

GID_SIZE = 16
SIZE = 8 + 8 + 1 + GID_SIZE
_LAYOUT = struct.Struct("<qqB16s")


class AttachmentError(ValueError):
    """Bytes that are not an rmw_zenoh attachment."""


@dataclass(frozen=True)
class Attachment:
    """Sequence number, source timestamp (ns since the epoch) and source GID."""

    sequence_number: int
    source_timestamp_ns: int
    source_gid: bytes

    def encode(self) -> bytes:
        """The 33 bytes.

        >>> Attachment(1, 2, bytes(16)).encode().hex()[:34]
        '0100000000000000020000000000000010'
        """
        if len(self.source_gid) != GID_SIZE:
            raise AttachmentError(f"source_gid: {len(self.source_gid)} bytes, expected 16")
        return _LAYOUT.pack(self.sequence_number, self.source_timestamp_ns, 16, self.source_gid)

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Parse 33 bytes; raise :class:`AttachmentError` naming what is wrong."""
        if len(data) != SIZE:
            raise AttachmentError(f"attachment of {len(data)} bytes, expected {SIZE}")
        seq, stamp, length, gid = _LAYOUT.unpack(data)
        if length != GID_SIZE:
            raise AttachmentError(f"GID length byte {length}, expected 16")
        return cls(seq, stamp, gid)


def gid_for(token_key: str) -> bytes:
    """A 16-byte GID derived from an entity's liveliness token.

    rmw_zenoh hashes the token with XXH3-128; any stable 16-byte digest of it
    serves (receivers compare GIDs, they never recompute them), so the
    standard library's BLAKE2b is used.
    """
    return hashlib.blake2b(token_key.encode(), digest_size=GID_SIZE).digest()
