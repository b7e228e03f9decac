"""What the bag libraries raise at a damaged bag, so that the readers catch exactly that.

Found by damaging bags written with rosbags (bytes overwritten at random, files cut at
random points) and reading them back, and by reading the libraries' parsers:

- rosbags' AnyReader (open, messages, deserialize) raises its own errors (AnyReaderError,
  and rosbag2's ReaderError unwrapped while iterating messages) and, from its record
  parsers, struct.error, KeyError (a type name in a schema gone wrong), TypeError,
  ValueError (UnicodeDecodeError too), OverflowError and MemoryError (a length field
  gone huge) and OSError (a seek before the start, or the file itself unreadable).
- mcap's NonSeekingReader (bag-recover streams a killed bag with it) raises McapError
  (EndOfFile at a cut, InvalidMagic, an unknown channel id), struct.error, ValueError
  (UnicodeDecodeError, CRCValidationError) and OverflowError; a damaged compressed
  chunk raises zstandard's ZstdError or lz4's RuntimeError.
- a channel's schema (ros2msg / ros2idl text) that does not parse raises TypesysError,
  KeyError (an unknown field type), UnicodeDecodeError, or SyntaxError (rosbags compiles
  the types it parses, and a damaged field name can make that code invalid).
- a channel's offered QoS (YAML) that does not parse raises ReaderError (bad YAML),
  KeyError, TypeError, AttributeError or ValueError (a profile of the wrong shape).

Anything else is a defect (here or in the library) and keeps its traceback.
"""

from __future__ import annotations

import struct

import zstandard
from mcap.exceptions import McapError
from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.typesys import TypesysError

__all__ = ["BAG_READ_ERRORS", "MCAP_RECORD_ERRORS", "SCHEMA_ERRORS", "QOS_ERRORS", "error_text"]

Errors = tuple[type[Exception], ...]

#: Reading a bag with rosbags' AnyReader: opening it, iterating and decoding messages.
BAG_READ_ERRORS: Errors = (
    AnyReaderError,
    ReaderError,
    struct.error,
    KeyError,
    TypeError,
    ValueError,
    OverflowError,
    MemoryError,
    OSError,
)

#: The next record of mcap's NonSeekingReader: a cut or damaged file.
MCAP_RECORD_ERRORS: Errors = (
    McapError,
    struct.error,
    ValueError,
    OverflowError,
    zstandard.ZstdError,
    RuntimeError,  # what lz4.frame.decompress raises (mcap depends on lz4 and zstandard)
)

#: Parsing a channel's schema into a typestore and hashing it.
SCHEMA_ERRORS: Errors = (TypesysError, KeyError, UnicodeDecodeError, SyntaxError)

#: Parsing a channel's offered_qos_profiles metadata (rosbags' parse_qos).
QOS_ERRORS: Errors = (ReaderError, KeyError, TypeError, AttributeError, ValueError)


def error_text(exc: BaseException) -> str:
    """What a library raised, in one line; the type is named where the text alone is
    unclear (a KeyError's text is only the key, an EndOfFile has none)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, AnyReaderError | ReaderError) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
