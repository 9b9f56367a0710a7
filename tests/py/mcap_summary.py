"""Reads an MCAP file with Foxglove's Python `mcap` package (a reader from
another codebase than the Rust crate that wrote it) and prints, as JSON,
each topic's schema name, schema encoding, message encoding and message
count, whether log times never decrease, and the message total.

Usage: python3 mcap_summary.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader


def main(path):
    topics = {}
    last = None
    ordered = True
    total = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = topics.setdefault(
                channel.topic,
                {
                    "schema": schema.name if schema else "",
                    "schema_encoding": schema.encoding if schema else "",
                    "encoding": channel.message_encoding,
                    "count": 0,
                },
            )
            t["count"] += 1
            json.loads(message.data)
            if last is not None and message.log_time < last:
                ordered = False
            last = message.log_time
            total += 1
    print(json.dumps({"topics": topics, "ordered": ordered, "messages": total}))


if __name__ == "__main__":
    main(sys.argv[1])
