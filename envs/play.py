"""The terminal play loop shared by the domains' ``--play``: one action per key read from
standard input a line at a time, the domain's view after each, and auto-reset after an episode
ends, as ``step`` does. A domain supplies only its keys and how to show a state."""

import sys

import jax


def play(env, params, key, keys, show, place, terminated_why, stdin=sys.stdin, out=sys.stdout):
    """Drive ``env`` by keys: ``keys`` maps a character to an action index, ``show(state,
    labels)`` prints the domain's view, ``place`` names what starts again ("the map") and
    ``terminated_why`` what ended an episode that terminated rather than hit its time limit.
    ``q`` quits."""
    key, sub = jax.random.split(key)
    _, state = env.reset(sub, params)
    show(state, jax.jit(env.labels)(state, params))
    print("keys: " + " ".join(f"{k}={env.actions[i]}" for k, i in keys.items()) + " q=quit",
          file=out)
    for line in stdin:
        for ch in line.strip():
            if ch == "q":
                return
            if ch not in keys:
                print(f"unknown key {ch!r}", file=out)
                continue
            key, sub = jax.random.split(key)
            _, state, _, terminated, truncated, info = env.step(sub, state, keys[ch], params)
            print(f"> {env.actions[keys[ch]]}", file=out)
            show(state, info["labels"])
            if terminated or truncated:
                why = terminated_why if terminated else "time limit reached"
                print(f"episode over ({why}); {place} starts again", file=out)
