#!/usr/bin/env python3
"""Read a spheropod study store from Python without creating anything beside it.

    python3 examples/read_store.py results/spheropod.sqlite

works on a read-only file or mount, and while a study writes the store. The function is the
one README.md shows; tests/store_hardening.rs runs this file on a read-only store.
"""
import os
import sqlite3
import sys
import urllib.parse


def read_store(path):
    """Open a store for reading only, creating nothing beside it (works on a read-only file or
    mount): immutable when no study has it open, else read-only through the study's -wal log."""
    mode = "mode=ro" if os.path.exists(path + "-wal") else "mode=ro&immutable=1"
    return sqlite3.connect(f"file:{urllib.parse.quote(os.path.abspath(path))}?{mode}", uri=True)


if __name__ == "__main__":
    con = read_store(sys.argv[1])
    n, survivors = con.execute("SELECT count(*), COALESCE(sum(survivor), 0) FROM trials").fetchone()
    (code,) = con.execute("SELECT code_version FROM studies").fetchone()
    print(f"{n} trials, {survivors} survivors, made by {code}")
