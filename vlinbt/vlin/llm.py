"""LLM interpreter for any OpenAI-compatible chat-completions endpoint (DeepSeek, Ollama, vLLM, llama.cpp).

Configured by arguments or the environment: ``VLINBT_LLM_BASE_URL``, ``VLINBT_LLM_MODEL`` and
``VLINBT_LLM_API_KEY``. The key is read from the environment only and never appears in a message, a log
line or an exception. The model's answer is data: the PDDL is cut out of it and handed to the checks;
nothing of it is evaluated. Needs the optional extra ``llm`` (the ``openai`` package), imported lazily.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import time
from collections.abc import Sequence

from vlinbt.errors import ConfigError, LLMError
from vlinbt.vlin.interpreter import InstructionError, Round, register_interpreter
from vlinbt.vlin.problem_writer import scene_init, scene_objects
from vlinbt.vlin.scene import SceneDescription

__all__ = [
    "OpenAIInterpreter",
    "extract_problem",
    "build_messages",
    "ENV_BASE_URL",
    "ENV_MODEL",
    "ENV_API_KEY",
    "MAX_REPLY_CHARS",
]

log = logging.getLogger(__name__)

ENV_BASE_URL = "VLINBT_LLM_BASE_URL"
ENV_MODEL = "VLINBT_LLM_MODEL"
ENV_API_KEY = "VLINBT_LLM_API_KEY"

# Far above any office problem (a few kB) and above max_tokens=8192 of thinking; a longer answer is a
# broken or hostile endpoint, and parsing megabytes would stall the loop for tens of seconds.
MAX_REPLY_CHARS = 200_000

SYSTEM_PROMPT = (
    "You translate a robot instruction into a PDDL problem for a given domain. Use only the domain's "
    "types, predicates and the objects of the scene (declare no other object). :init lists only true "
    "facts (no 'not'). The goal uses only predicates the domain's actions change. "
    "Answer with the complete problem in one ```pddl code block."
)

# One worked example. Its objects (stapler, shelf) are deliberately not in any real scene, so a problem
# that copies them fails with 'undefined-object' and a message that says so.
EXAMPLE = """\
Example scene: arms: left. items: stapler. surfaces: shelf. drawers: drawer_a (closed).
Example facts: (hand-empty left) (closed drawer_a) (on stapler shelf) (can-reach left shelf) (can-reach left drawer_a)
Example instruction: "put the stapler in the drawer"
Example answer:
```pddl
(define (problem example)
  (:domain office)
  (:objects left - arm stapler - item shelf - surface drawer_a - drawer)
  (:init (hand-empty left) (closed drawer_a) (on stapler shelf)
         (can-reach left shelf) (can-reach left drawer_a))
  (:goal (and (in stapler drawer_a))))
```"""


def _describe_scene(scene: SceneDescription) -> str:
    lines = ["Objects by PDDL type:"]
    for kind, names in scene_objects(scene).items():
        lines.append(f"  {kind}: {', '.join(names)}")
    lines.append("Facts true now (perception and beliefs; copy them into :init):")
    lines.append("  " + " ".join(scene_init(scene)))
    hidden = [o.name for o in scene.of_kind("item") if not o.visible and not o.on and not o.inside]
    if hidden:
        lines.append(
            f"Not seen by any camera: {', '.join(hidden)}. (maybe-in ITEM DRAWER) marks where one may be; "
            "the inspect action looks into an open drawer."
        )
    if scene.checked_empty:
        lines.append(f"Checked and empty: {', '.join(sorted(scene.checked_empty))}.")
    for note in scene.notes:
        lines.append(f"Note: {note}")
    return "\n".join(lines)


def build_messages(
    instruction: str, scene: SceneDescription, domain_text: str, feedback: Sequence[Round] = ()
) -> list[dict[str, str]]:
    """The chat: system rules; domain + scene + example + instruction; then each rejected try and why."""
    user = (
        f"Domain:\n```pddl\n{domain_text.strip()}\n```\n\n{_describe_scene(scene)}\n\n{EXAMPLE}\n\n"
        f'Instruction: "{instruction}"\nWrite the problem for this scene and instruction.'
    )
    messages = [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": user}]
    for r in feedback:
        messages.append({"role": "assistant", "content": f"```pddl\n{r.problem.strip()}\n```"})
        messages.append(
            {
                "role": "user",
                "content": f"That problem was rejected ({r.category}): {r.message}\n"
                "Fix exactly this and answer with the whole corrected problem in one ```pddl block.",
            }
        )
    return messages


def _strip_thinking(text: str) -> str:
    # Reasoning models (DeepSeek R1, QwQ) put their thoughts in <think>...</think> before the answer.
    while "<think>" in text:
        start = text.index("<think>")
        end = text.find("</think>", start)
        text = text[:start] + (text[end + len("</think>") :] if end >= 0 else "")
    return text


def _balanced_from(text: str, start: int) -> str:
    depth = 0
    i = start
    while i < len(text):
        ch = text[i]
        if ch == ";":  # a PDDL comment runs to the end of the line
            nl = text.find("\n", i)
            i = len(text) if nl < 0 else nl
            continue
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                return text[start : i + 1]
        i += 1
    return text[start:]  # unbalanced: the checks will say which '(' is never closed


def extract_problem(answer: str) -> str:
    """Cut the PDDL problem out of a chat answer (prose, markdown fences, <think> blocks).

    Prefers a fenced block holding ``(define``; then the first ``(define`` in the text, up to its matching
    parenthesis (a greedy regex would run to the last ')' of any trailing prose, and the lazy-flag
    placement in ViLaIn's pattern fails on Python 3.11+). Returns the stripped answer if there is none.
    """
    text = _strip_thinking(answer)
    pos = 0
    while True:
        fence = text.find("```", pos)
        if fence < 0:
            break
        body_start = text.find("\n", fence)
        close = text.find("```", body_start if body_start >= 0 else fence + 3)
        if body_start < 0 or close < 0:
            break
        body = text[body_start + 1 : close]
        d = body.lower().find("(define")
        if d >= 0:
            return _balanced_from(body, d).strip()
        pos = close + 3
    d = text.lower().find("(define")
    if d >= 0:
        return _balanced_from(text, d).strip()
    return text.strip()


MAX_TIMEOUT_S = 3600.0


class _AttemptTimeout(Exception):
    """One request attempt ran past its wall-clock deadline."""


class OpenAIInterpreter:
    """Writes the problem with a chat model behind an OpenAI-compatible endpoint.

    timeout_s bounds each HTTP attempt as a whole (not only each read: an endpoint that drips a byte every
    few seconds is cut off too); max_retries bounds the retries (connection errors, 429, 5xx), so one call,
    and so one feedback round, takes at most (max_retries + 1) * timeout_s. max_tokens defaults to 8192
    so reasoning models can think before they answer.
    """

    name = "openai"

    def __init__(
        self,
        base_url: str,
        model: str,
        *,
        timeout_s: float = 60.0,
        max_retries: int = 2,
        max_tokens: int = 8192,
        temperature: float = 0.0,
    ) -> None:
        if not base_url:
            raise ConfigError(f"LLM interpreter: no endpoint; pass --llm-base-url or set {ENV_BASE_URL}")
        if not model:
            raise ConfigError(f"LLM interpreter: no model; pass --llm-model or set {ENV_MODEL}")
        if not (
            isinstance(timeout_s, (int, float))
            and math.isfinite(timeout_s)
            and 0 < timeout_s <= MAX_TIMEOUT_S
        ):
            raise ConfigError(
                f"LLM interpreter: --llm-timeout: expected seconds > 0 and <= {MAX_TIMEOUT_S:g}, got {timeout_s!r}"
            )
        if not isinstance(max_retries, int) or not 0 <= max_retries <= 10:
            raise ConfigError(f"LLM interpreter: --llm-retries: expected 0 to 10, got {max_retries!r}")
        if not isinstance(max_tokens, int) or max_tokens < 1:
            raise ConfigError(f"LLM interpreter: max_tokens: expected an integer >= 1, got {max_tokens!r}")
        self.base_url = base_url
        self.model = model
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.max_tokens = max_tokens
        self.temperature = temperature
        self._client = None

    @classmethod
    def from_env(cls, base_url: str | None = None, model: str | None = None, **kwargs) -> OpenAIInterpreter:
        """Arguments first, then VLINBT_LLM_BASE_URL / VLINBT_LLM_MODEL."""
        return cls(
            base_url or os.environ.get(ENV_BASE_URL, ""), model or os.environ.get(ENV_MODEL, ""), **kwargs
        )

    def __repr__(self) -> str:  # no key here, ever
        return (
            f"OpenAIInterpreter(base_url={self.base_url!r}, model={self.model!r}, timeout_s={self.timeout_s})"
        )

    @staticmethod
    def _key() -> str:
        # Local servers (Ollama, llama.cpp) need no key, but the client insists on a non-empty one.
        return os.environ.get(ENV_API_KEY) or "no-key"

    def _redact(self, text: str) -> str:
        key = os.environ.get(ENV_API_KEY)
        return text.replace(key, "***") if key else text

    def _get_client(self):
        if self._client is None:
            try:
                import openai
            except ImportError:
                raise LLMError(
                    "the LLM interpreter needs the 'openai' package: pip install 'vlinbt[llm]'"
                ) from None
            self._client = openai.OpenAI(
                base_url=self.base_url,
                api_key=self._key(),
                timeout=self.timeout_s,
                max_retries=0,  # complete() retries, each attempt under its own deadline
            )
        return self._client

    def _create_within_deadline(self, client, messages: list[dict[str, str]]):
        """One chat-completions request that returns or raises within ``timeout_s`` of wall time.

        The client's own timeout is per read; a body dripped byte by byte would pass it for ever. The
        request runs in a worker thread; at the deadline its connection is closed (the thread then ends
        with an error nobody waits for) and ``_AttemptTimeout`` is raised here.
        """
        box: dict[str, object] = {}
        done = threading.Event()

        def call() -> None:
            try:
                box["resp"] = client.chat.completions.create(
                    model=self.model,
                    messages=messages,
                    max_tokens=self.max_tokens,
                    temperature=self.temperature,
                )
            except BaseException as exc:  # handed to the caller's thread
                box["exc"] = exc
            finally:
                done.set()

        worker = threading.Thread(target=call, name="vlinbt-llm-request", daemon=True)
        worker.start()
        if not done.wait(self.timeout_s):
            self._client = None  # a fresh client (and connection pool) for the next attempt
            with contextlib.suppress(Exception):
                client.close()
            raise _AttemptTimeout()
        if "exc" in box:
            raise box["exc"]  # type: ignore[misc]
        return box["resp"]

    def _create(self, messages: list[dict[str, str]]):
        """``_create_within_deadline`` with ``max_retries`` retries on timeouts, connection errors,
        429 and 5xx (a short back-off between attempts)."""
        import openai

        for attempt in range(self.max_retries + 1):
            try:
                return self._create_within_deadline(self._get_client(), messages)
            except (_AttemptTimeout, openai.APIConnectionError, openai.RateLimitError) as exc:
                last = exc
            except openai.APIStatusError as exc:
                if exc.status_code < 500:
                    raise
                last = exc
            if attempt < self.max_retries:
                time.sleep(min(0.5 * 2**attempt, 4.0))
        raise last

    def complete(self, messages: list[dict[str, str]]) -> str:
        """One chat completion; LLMError (naming endpoint and model, never the key) on any failure."""
        self._get_client()
        import openai  # present: _get_client checked

        where = f"{self.base_url} (model {self.model})"
        t0 = time.perf_counter()
        try:
            resp = self._create(messages)
        except (openai.APITimeoutError, _AttemptTimeout):
            raise LLMError(
                f"LLM endpoint {where} did not answer within {self.timeout_s:g} s "
                f"({self.max_retries + 1} attempt(s))"
            ) from None
        except openai.APIConnectionError as exc:
            cause = self._redact(str(exc.__cause__ or exc))
            raise LLMError(f"cannot reach LLM endpoint {where}: {cause}") from None
        except openai.AuthenticationError:
            raise LLMError(f"LLM endpoint {where} rejected the API key (set {ENV_API_KEY})") from None
        except openai.APIStatusError as exc:
            raise LLMError(
                f"LLM endpoint {where} answered HTTP {exc.status_code}: {self._redact(str(exc))[:300]}"
            ) from None
        except openai.OpenAIError as exc:
            raise LLMError(
                f"LLM endpoint {where} failed: {type(exc).__name__}: {self._redact(str(exc))[:300]}"
            ) from None
        except ValueError as exc:  # the client parses the body itself: a broken JSON body lands here
            raise LLMError(
                f"LLM endpoint {where} answered invalid JSON ({type(exc).__name__}: {str(exc)[:120]})"
            ) from None
        try:
            content = resp.choices[0].message.content or ""
        except (AttributeError, IndexError, TypeError):
            raise LLMError(f"LLM endpoint {where} answered without a message") from None
        if not isinstance(content, str):
            raise LLMError(f"LLM endpoint {where} answered a {type(content).__name__}, not text")
        # JSON may carry lone surrogates, which no file or log can encode: make them '?'
        content = content.encode("utf-8", "replace").decode("utf-8")
        if len(content) > MAX_REPLY_CHARS:
            raise LLMError(
                f"LLM endpoint {where} answered {len(content):,} characters, more than the "
                f"{MAX_REPLY_CHARS:,} a problem may take"
            )
        log.info(
            "LLM %s answered %d characters in %.0f ms", where, len(content), (time.perf_counter() - t0) * 1000
        )
        return content

    def interpret(
        self, instruction: str, scene: SceneDescription, domain_text: str, feedback: Sequence[Round] = ()
    ) -> str:
        if not instruction or not instruction.strip():
            raise InstructionError("empty instruction: say what the robot should do")
        answer = self.complete(build_messages(instruction, scene, domain_text, feedback))
        return extract_problem(answer)


register_interpreter("openai", OpenAIInterpreter.from_env)
