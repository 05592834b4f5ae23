"""The recorder's writing options, apart from the writer (no mcap import: parameter specs and
the docs read them)."""

DEFAULT_CHUNK_SIZE = 1024 * 1024  # bytes of uncompressed records per chunk
COMPRESSION_NAMES = ("zstd", "lz4", "none")  # MCAP chunk compressions
FILE_COMPRESSION_NAMES = ("zstd",)  # rosbag2 compression_mode FILE: the formats it has
