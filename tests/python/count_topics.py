#!/usr/bin/env python3
"""Counts messages per topic in MCAP files with the official Python reader (a second,
independent reader of our logs). Prints {path: {topic: count}} as JSON."""
import sys, json, collections
from mcap.reader import make_reader
out = {}
for path in sys.argv[1:]:
    c = collections.Counter()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            c[channel.topic] += 1
    out[path] = dict(c)
print(json.dumps(out))
