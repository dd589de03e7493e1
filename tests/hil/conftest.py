"""Fixtures for the HIL tests (definitions in hil_support.py, importable by the test modules)."""
from hil_support import (fake_gen_dir, host_fw, m4f_elf, m4f_rt_elf, plant, qemu,  # noqa: F401
                         sil_ctl)
