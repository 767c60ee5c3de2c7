#!/usr/bin/env python3
"""Compares two output files byte for byte, less what differs on every run by
design: a .vdb file's UUID (36 characters after the 21-byte header start) and
an EXR's renderTime attribute (a float). Exit 0 if equal, 1 if not.

Usage: same_output.py A B"""
import sys


def normalised(path):
    data = bytearray(open(path, 'rb').read())
    if data[:4] == b' BDV':
        data[21:57] = b'\0' * 36
    elif data[:4] == b'\x76\x2f\x31\x01':  # OpenEXR magic
        key = b'renderTime\0float\0'
        i = data.find(key)
        if i >= 0:
            v = i + len(key) + 4  # after the 4-byte attribute size
            data[v:v + 4] = b'\0' * 4
    return bytes(data)


a, b = sys.argv[1], sys.argv[2]
sys.exit(0 if normalised(a) == normalised(b) else 1)
