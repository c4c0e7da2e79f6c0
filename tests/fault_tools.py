"""Helpers of the fault tests (issue 12): a read-only folder, also for root."""
import contextlib
import os
import subprocess

import pytest


@contextlib.contextmanager
def read_only(folder):
    """``folder`` read-only inside the block: ``chmod 555``, or for root a read-only bind mount.

    (Root writes through permission bits, so there only a read-only file system
    refuses; the test is skipped where neither can be arranged.)
    """
    folder = str(folder)
    if os.geteuid() != 0:
        mode = os.stat(folder).st_mode
        os.chmod(folder, 0o555)
        try:
            yield folder
        finally:
            os.chmod(folder, mode)
        return
    ok = subprocess.run(["mount", "--bind", folder, folder], capture_output=True).returncode == 0
    if ok and subprocess.run(["mount", "-o", "remount,bind,ro", folder, folder],
                             capture_output=True).returncode != 0:
        subprocess.run(["umount", folder], capture_output=True)
        ok = False
    if not ok:
        pytest.skip("cannot make a read-only folder here (root without mount)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", folder], capture_output=True)
