"""Preset text for every interaction kind: what a user would type, and what an observer would say.

`preset_prompts()` is the table the planner's prompt list is built from; every clip
carries a random handful of these as its paraphrases.
"""

from __future__ import annotations

# kind -> (imperative prompts addressed to the reactor, descriptions of the reaction)
_TABLE: dict[str, tuple[list[str], list[str]]] = {
    "wave": (
        ["wave back", "wave back at me", "say hi back", "wave hello to me", "greet me with a wave"],
        [
            "the person waves back at the other",
            "someone returns a wave",
            "a person raises a hand and waves in reply",
            "the reactor answers the greeting with a wave",
        ],
    ),
    "handshake": (
        ["shake my hand", "shake hands with me", "take my hand and shake it", "come shake my hand"],
        [
            "the person steps in and shakes the other's hand",
            "two people shake hands",
            "someone walks up and takes the offered hand in a handshake",
            "the reactor accepts the handshake",
        ],
    ),
    "high_five": (
        ["give me a high five", "high five", "slap my hand", "up top, high five me"],
        [
            "the person gives the other a high five",
            "two people slap raised palms together",
            "someone answers a raised hand with a high five",
            "the reactor meets the raised palm above the shoulder",
        ],
    ),
    "push": (
        ["stumble back when I push you", "react to my push", "get pushed back", "take the shove and recover"],
        [
            "the person is shoved and stumbles backwards, then regains balance",
            "someone gets pushed and staggers back a few steps",
            "the reactor is knocked back and catches themselves",
            "a person recovers their balance after a push",
        ],
    ),
    "bow": (
        ["bow back", "bow to me", "return my bow", "bow politely"],
        [
            "the person bows back to the other",
            "someone returns a bow",
            "two people bow to each other",
            "the reactor answers the bow with a bow",
        ],
    ),
    "hug": (
        ["give me a hug", "hug me", "come here and hug me", "hug me back"],
        [
            "the person steps in and hugs the other",
            "two people embrace",
            "someone answers open arms with a hug",
            "the reactor wraps their arms around the other person",
        ],
    ),
    "punch": (
        ["dodge my punch", "block my punch", "defend yourself", "don't get hit"],
        [
            "the person dodges or blocks a punch",
            "someone evades an incoming punch",
            "the reactor ducks, leans away or raises a guard against a punch",
            "a person defends against a jab",
        ],
    ),
    "walk_at": (
        ["get out of my way", "make way", "step aside", "move, I'm coming through"],
        [
            "the person steps aside or backs away from someone walking straight at them",
            "someone makes way for an approaching person",
            "the reactor gets out of the other's path",
            "a person backs off as the other walks toward them",
        ],
    ),
    "walk_past": (
        ["watch me walk by", "turn to face me as I pass", "follow me with your eyes", "keep facing me"],
        [
            "the person turns to face someone walking past",
            "someone follows a passer-by with their gaze and body",
            "the reactor turns on the spot to keep the other in view",
            "a person watches the other walk by",
        ],
    ),
    "beckon": (
        ["come here", "come over here", "come closer", "walk over to me"],
        [
            "the person walks over to the one beckoning them",
            "someone approaches when waved over",
            "the reactor answers a beckoning hand by coming closer",
            "a person comes when called over",
        ],
    ),
    "point": (
        ["look over there", "look where I'm pointing", "turn and look at that", "check that out"],
        [
            "the person looks and turns where the other points",
            "someone follows a pointing gesture with their gaze",
            "the reactor turns toward the spot being pointed at",
            "a person looks in the direction shown",
        ],
    ),
    "talk": (
        ["let's talk", "chat with me", "have a conversation with me", "listen and answer me"],
        [
            "two people have a conversation with hand gestures",
            "the person listens, nods and then replies",
            "someone chats with the other, taking turns to speak",
            "the reactor nods along and then gestures while talking",
        ],
    ),
    "free": (
        ["just stand there", "stay where you are", "wait there", "do nothing", "ignore me"],
        [
            "the person stands idly while the other moves around",
            "someone waits in place, shifting weight",
            "the reactor idles and glances at the other now and then",
            "a person stands relaxed while the other does their own thing",
        ],
    ),
    "idle": (
        ["stay calm", "relax", "stand still", "hold still"],
        [
            "two people stand quietly facing each other",
            "the person stands calmly while the other stands still",
            "nobody moves; both wait in place",
            "the reactor stays relaxed and still",
        ],
    ),
}


def preset_prompts() -> dict[str, dict[str, list[str]]]:
    """{kind: {"imperative": [...], "description": [...]}} for every kind the generator makes."""
    return {k: {"imperative": list(imp), "description": list(desc)} for k, (imp, desc) in _TABLE.items()}


def texts_for(kind: str, rng, n: int = 4) -> list[str]:
    """A random mix of imperative prompts and descriptions (at least one of each) for one clip."""
    imp, desc = _TABLE[kind]
    pool = [imp[i] for i in rng.permutation(len(imp))[:2]] + [desc[i] for i in rng.permutation(len(desc))[:2]]
    extra = [t for t in imp + desc if t not in pool]
    pool += [extra[i] for i in rng.permutation(len(extra))[: max(n - 4, 0)]]
    return pool
