"""What the reference Python `mcap` reader gets out of a telemetry file.

usage: mcap_span.py FILE stream|indexed

stream: the non-seeking reader, record by record from the start, up to the
first damaged record (what a reader can salvage from a crashed file).
indexed: the seeking reader through the summary section (fails without one).
Prints JSON: messages, first_ns, last_ns, error (why reading stopped, or null).
"""

import json
import sys

from mcap.reader import NonSeekingReader, SeekingReader


def main() -> None:
    path, mode = sys.argv[1], sys.argv[2]
    count, first, last, error = 0, None, None, None
    with open(path, "rb") as f:
        reader = NonSeekingReader(f) if mode == "stream" else SeekingReader(f)
        try:
            # In write order: log-time order would read the whole file first.
            for _schema, _channel, message in reader.iter_messages(log_time_order=False):
                count += 1
                first = message.log_time if first is None else min(first, message.log_time)
                last = message.log_time if last is None else max(last, message.log_time)
        except Exception as e:  # the reader's own errors differ by version: report any
            error = f"{type(e).__name__}: {e}"
    print(json.dumps({"messages": count, "first_ns": first, "last_ns": last, "error": error}))


if __name__ == "__main__":
    main()
