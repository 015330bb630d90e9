"""``python -m bcfrepl.report`` (``make report``): build the replication report and print its path."""

from . import build

if __name__ == "__main__":
    print(build())
