#!/usr/bin/env python3
"""Benchmark harness (guide/bench.md); the implementation lives in clfx/bench.py so `clfx`-installed
environments can run it too. Usage: python tools/bench.py [--device SEL] [--sizes 720p,1080p,4k] [--json F]"""
import sys

from clfx.bench import main

sys.exit(main())
