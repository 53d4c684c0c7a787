"""The sizes a recording may hold, defined once: what every reader takes and every writer
(``BagWriter``: `record`, the node's record_path, `recover`, `demo`) keeps within.

A message lies in one chunk, and a chunk is read whole, so the message bound is the chunk
bound less what else a chunk of one message holds: its 31-byte message record header and
the schema and channel records registered since the previous chunk (a few kB; at most
``CHUNK_HEADROOM``). What a writer takes is thus always what the readers read.
"""
from __future__ import annotations

#: a chunk's uncompressed size bound, checked on the size it declares before anything is
#: allocated and on the bytes it actually gives while it is decompressed (a 37 kB zstd
#: chunk can expand to 1 GiB). Writers close a chunk at about 1 MiB (rosbag2: 768 KiB,
#: BagWriter's chunk_size); only a single message bigger than that makes a larger one.
MAX_CHUNK_BYTES = 64 * 2**20
#: any one record's bound, checked on the length it declares before it is read: a chunk's
#: compressed data (at most its bound, plus what a compressor adds to data that does not
#: compress: zstd a few bytes per 128 KiB block, lz4 about 0.4 %) or a message outside
#: chunks. A longer one is skipped as a corrupt record and counted; the reader goes on.
MAX_RECORD_BYTES = MAX_CHUNK_BYTES + 2**20
#: room in a chunk for what is not the message: its record header and the schema and
#: channel records registered since the last chunk
CHUNK_HEADROOM = 2**20
#: the largest message (CDR bytes) a recording holds: a writer refuses a longer one
#: (``MessageTooLargeError``), and `record` skips it, counts it and says so per topic
MAX_MESSAGE_BYTES = MAX_CHUNK_BYTES - CHUNK_HEADROOM
#: the length of a message record's header in a chunk: opcode (1), length (8), channel
#: id (2), sequence (4), log and publish times (8 + 8)
MESSAGE_RECORD_HEADER = 31
