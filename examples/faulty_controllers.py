"""Misbehaving ``exec:`` controllers, one per fault kind, for the tests of scenarios/external.py.

Usage: ``python examples/faulty_controllers.py MODE [STEP]``

The controller speaks the protocol correctly (answers ``[0, 0]``) except at step number STEP
(default 2, counted from 0) of episode 0, where it misbehaves according to MODE:

  crash         writes a line to stderr and exits with status 3
  hang          never answers (sleeps)
  garbage       answers a line that is not JSON
  notobject     answers a JSON list instead of an object
  missing       answers an object without "action"
  nan           answers [NaN, 0]
  wrong_length  answers a one-component action
  early_exit    exits with status 0
  huge          answers one line of 1 MiB
  oob           answers [100, -100] (out of bounds: clipped, not a fault) at every step
  chatty        writes 1 MiB to stderr at every step, then answers normally
  noready       never answers hello
  unsolicited   answers reset with a line (reset takes no answer)
  good          never misbehaves

Later episodes (after the bench restarts the program) are clean, so a test can check that
the restart works. Standard library only.
"""

import json
import sys
import time

MODE = sys.argv[1] if len(sys.argv) > 1 else "good"
STEP = int(sys.argv[2]) if len(sys.argv) > 2 else 2


def send(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def main():
    episode, step = None, 0
    for line in sys.stdin:
        msg = json.loads(line)
        kind = msg.get("type")
        if kind == "hello":
            if MODE == "noready":
                time.sleep(3600)
            send({"type": "ready"})
        elif kind == "reset":
            episode, step = msg.get("episode"), 0
            if MODE == "unsolicited":
                send({"type": "ok"})
        elif kind == "step":
            bad = episode == 0 and step == STEP
            step += 1
            if MODE == "oob":
                send({"action": [100.0, -100.0]})
                continue
            if MODE == "chatty":
                sys.stderr.write("x" * (1 << 20) + "\n")
                sys.stderr.flush()
            if not bad:
                send({"action": [0.0, 0.0]})
            elif MODE == "crash":
                sys.stderr.write("faulty controller: simulated crash\n")
                sys.stderr.flush()
                sys.exit(3)
            elif MODE == "hang":
                time.sleep(3600)
            elif MODE == "garbage":
                sys.stdout.write("this is not json\n")
                sys.stdout.flush()
            elif MODE == "notobject":
                send([0.0, 0.0])
            elif MODE == "missing":
                send({"accel": 0.0})
            elif MODE == "nan":
                sys.stdout.write('{"action": [NaN, 0.0]}\n')  # Python's json accepts NaN
                sys.stdout.flush()
            elif MODE == "wrong_length":
                send({"action": [0.0]})
            elif MODE == "early_exit":
                sys.exit(0)
            elif MODE == "huge":
                send({"action": [0.0, 0.0], "padding": "x" * (1 << 20)})
            else:
                send({"action": [0.0, 0.0]})
        elif kind == "close":
            return


if __name__ == "__main__":
    main()
