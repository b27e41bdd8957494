"""Where a bag's files are: the rosbag2 folder, and the bare ``.mcap`` of older recordings.

``ros2 bag record -s mcap -o NAME`` (rosbag2_cpp jazzy, ``SequentialWriter::open``) creates the
folder ``NAME/``, refuses one that exists, writes ``NAME/NAME_0.mcap`` (``_1``, ``_2`` ... when
it splits) and, on close only, ``NAME/metadata.yaml``. A folder without ``metadata.yaml`` is a
recording that did not finish. Bags recorded before this layout are one ``.mcap`` file.
"""

import os
import re

METADATA_FILE = "metadata.yaml"
MCAP_SUFFIX = ".mcap"
CRASHED_SUFFIX = ".crashed"  # reindex keeps the original of a repaired file as <file>.crashed
MAGIC = b"\x89MCAP0\r\n"
# rosbag2_cpp reindexer.cpp: storage files are named ".+_(\d+)\.([a-zA-Z0-9])+".
_SPLIT = re.compile(r".+_(\d+)\.mcap")


class BagError(ValueError):
    """Not a bag, or a bag that cannot be read; the message is one line naming the path."""


def is_file_layout(path: str) -> bool:
    """True for the old single-file layout: a path ending in ``.mcap``."""
    return path.endswith(MCAP_SUFFIX)


def storage_file(folder: str) -> str:
    """``NAME/NAME_0.mcap``: the first (and, for this recorder, only) file of a bag folder."""
    name = os.path.basename(os.path.normpath(folder))
    return os.path.join(folder, f"{name}_0{MCAP_SUFFIX}")


def metadata_path(folder: str) -> str:
    return os.path.join(folder, METADATA_FILE)


def is_bag_folder(path: str) -> bool:
    """A folder that already holds a bag (a ``metadata.yaml`` or an ``.mcap`` file)."""
    if not os.path.isdir(path):
        return False
    return os.path.exists(metadata_path(path)) or bool(_mcap_names(path))


def _split_number(name: str) -> tuple[int, str]:
    match = _SPLIT.fullmatch(name)
    return (int(match.group(1)) if match else -1, name)


def _mcap_names(folder: str) -> list[str]:
    names = [n for n in os.listdir(folder) if n.endswith(MCAP_SUFFIX)]
    return sorted(names, key=_split_number)


def folder_files(folder: str, relative_paths: list[str] | None = None) -> list[str]:
    """The ``.mcap`` files of a bag folder: those ``metadata.yaml`` lists if given, else every
    ``*.mcap`` in split order (``.crashed`` originals are not among them)."""
    names = relative_paths if relative_paths else _mcap_names(folder)
    files = [os.path.join(folder, os.path.basename(n)) for n in names]
    if not files:
        raise BagError(f"{folder}: no .mcap file in this folder")
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        raise BagError(f"{folder}: {METADATA_FILE} lists {missing[0]}, which does not exist")
    return files


def check_mcap_file(path: str) -> int:
    """The size of ``path`` if it starts with the MCAP magic; BagError otherwise."""
    try:
        with open(path, "rb") as f:
            magic = f.read(len(MAGIC))
            size = os.fstat(f.fileno()).st_size
    except FileNotFoundError:
        raise BagError(f"{path}: no such file or folder") from None
    except IsADirectoryError:
        raise BagError(f"{path}: a folder where an .mcap file was expected") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    if magic != MAGIC:
        raise BagError(f"{path}: not an MCAP file")
    return size
