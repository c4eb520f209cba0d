"""Where batch renders write: the output folder check and the file names of a frame (no bpy).

Used by the batch loop (``swiss_sss_addon.batch``), its command line (``swiss_sss_addon.cli``) and
the Render S(wi)SS Frames operator, so all three refuse the same folders with the same message.
"""
import os
import tempfile

from .errors import OutputFolderError

PARTIAL = ".partial"                    # a file being written: <name>.partial.exr until it is complete
SCRATCH_PREFIX = ".swiss_sss_tmp_"      # + pid: the File Output's scratch folder of a running job


def check_output_dir(path, unsaved_file=False, as_typed=None, label="Output Folder"):
    """The absolute output folder, created when missing and proven writable.

    path: the folder as resolved (Blender's ``//`` already expanded). A relative result is refused:
    in an unsaved file ``//`` stays relative to the process's working folder, which is not where a
    user looks for the frames (``unsaved_file`` and ``as_typed`` only make that message precise).
    label: the field's name in the user interface, for the messages.
    Raises OutputFolderError naming the folder and the fix.
    """
    what = label.lower()
    shown = as_typed if as_typed is not None else path
    if path is None or not str(path).strip():
        raise OutputFolderError("no {}: choose {} {}".format(what, "an" if label[0] in "AEIOU" else "a", label))
    path = str(path).strip()
    if as_typed is not None and not os.path.isabs(path):
        raise OutputFolderError("{} {!r} is relative{}; save the file first or choose an absolute {}".format(
            what, shown, " to the .blend file, which is not saved" if unsaved_file else "", label))
    path = os.path.abspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise OutputFolderError("{} {} is a file; choose a folder as {}".format(what, path, label))
    try:
        os.makedirs(path, exist_ok=True)
        handle, probe = tempfile.mkstemp(prefix=".swiss_sss_write_test_", dir=path)
        os.close(handle)
        os.remove(probe)
    except OSError as error:
        raise OutputFolderError("{} {} is not writable ({})".format(what, path, error.strerror or error))
    return path


def frame_paths(output_dir, name, frame):
    """{"passes", "beauty", "components"}: the three EXRs of one frame."""
    base = os.path.join(output_dir, "{}_{:04d}".format(name, frame))
    return {"passes": base + ".exr", "beauty": base + "_beauty.exr", "components": base + "_components.exr"}


def partial_path(path):
    """The name a file is written under until it is complete (``x.exr`` -> ``x.partial.exr``)."""
    root, extension = os.path.splitext(path)
    return root + PARTIAL + extension


def scratch_dir(output_dir, pid=None):
    return os.path.join(output_dir, "{}{}".format(SCRATCH_PREFIX, os.getpid() if pid is None else pid))


def _running(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # someone else's process: alive
        return True
    return True


def stale_scratch_dirs(output_dir):
    """Scratch folders of jobs that are no longer running (killed: their finally never ran)."""
    out = []
    for name in sorted(os.listdir(output_dir)) if os.path.isdir(output_dir) else ():
        if not name.startswith(SCRATCH_PREFIX):
            continue
        try:
            pid = int(name[len(SCRATCH_PREFIX):])
        except ValueError:
            continue
        if pid != os.getpid() and not _running(pid):
            out.append(os.path.join(output_dir, name))
    return out


# What an existing frame file must hold to count as finished (core.exr.verify).
REQUIRED_LAYERS = {"passes": ("Combined",), "beauty": (), "components": ("Image",)}
