"""``NumpyActor``: the learned reach actor's deterministic path (LSTM over the frames, MLP, tanh of the
mean) in float32 numpy, what ``vlinbt.policy.inference.ReachPolicy`` runs every control tick."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from vlinbt.policy.threads import one_blas_thread

if TYPE_CHECKING:  # torch loads with the networks only
    from vlinbt.policy.model import Actor

__all__ = ["NumpyActor"]


class NumpyActor:
    """The actor's deterministic path (LSTM over the frames, MLP, tanh of the mean) in float32 numpy.

    For a batch of one or two arms, torch's per-call overhead dominates; the same arithmetic in numpy
    runs several times faster and is bit-for-bit deterministic on one thread.

    The products run as OpenBLAS runs them fastest for the batch at hand while giving the numbers of
    the plain ``x @ W`` rows (the reference the tests hold the actor to): for two or three rows,
    ``W.T @ x.T`` (the transposed weights, kept contiguous) is 15-30% cheaper and, on this BLAS, the same
    to the bit. Which batch sizes take it is checked once per size against ``x @ W`` on random inputs
    (``_transposed_ok``), so a BLAS that sums differently keeps the plain products. The input product
    of a frame depends on that frame alone: ``input_gates`` computes it two frames at a time (the
    reference's grouping, one arm's two frames), and ``mean_action`` takes the previous frames'
    products when the caller kept them (``ReachPolicy`` does: last tick's current frame).
    """

    def __init__(self, actor: Actor) -> None:
        from vlinbt.policy.model import goal_prior

        self._goal_prior = goal_prior
        sd = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in actor.state_dict().items()}
        self.w_ih, self.w_hh = sd["enc.lstm.weight_ih_l0"].T.copy(), sd["enc.lstm.weight_hh_l0"].T.copy()
        self.b = sd["enc.lstm.bias_ih_l0"] + sd["enc.lstm.bias_hh_l0"]
        self.layers = [(sd[f"body.{i}.weight"].T.copy(), sd[f"body.{i}.bias"]) for i in (0, 2, 4)]
        self.hidden = self.w_hh.shape[0]
        self.act_dim = actor.cfg.act_dim
        self.frame_dim = actor.cfg.frame_dim
        self.residual = actor.cfg.residual
        # the same weights transposed (contiguous) and the biases as columns, for the column layout
        self._w_ih_t, self._w_hh_t = self.w_ih.T.copy(), self.w_hh.T.copy()
        self._b_col = self.b[:, None].copy()
        self._layers_t = [(w.T.copy(), bias[:, None].copy()) for w, bias in self.layers]
        self._ok: dict[int, bool] = {}

    def _transposed_ok(self, rows: int) -> bool:
        """Whether ``W.T @ x.T`` gives ``x @ W``'s numbers to the bit for ``rows`` rows, for every weight
        matrix (checked once per row count, on random inputs)."""
        ok = self._ok.get(rows)
        if ok is None:
            rng = np.random.default_rng(rows)
            ok = True
            for w, wt in [(self.w_ih, self._w_ih_t), (self.w_hh, self._w_hh_t)] + [
                (w, wt) for (w, _), (wt, _) in zip(self.layers, self._layers_t)
            ]:
                for _ in range(3):
                    x = rng.normal(0.0, 1.0, (rows, w.shape[0])).astype(np.float32)
                    ok = ok and np.array_equal(x @ w, (wt @ x.T).T)
            self._ok[rows] = ok
        return ok

    @one_blas_thread
    def input_gates(self, frames: np.ndarray) -> np.ndarray:
        """frames (n, >= frame_dim) float32 -> (n, 4H) ``frames @ W_ih + b``, as the reference computes
        it: in products of two frames (a lone last frame is paired with itself)."""
        if self._transposed_ok(2):
            return self.input_gate_columns(frames).T
        x = np.ascontiguousarray(frames[:, : self.frame_dim])
        n = x.shape[0]
        if n % 2:
            x = np.concatenate([x, x[-1:]])
        out = np.empty((x.shape[0], self.b.shape[0]), np.float32)
        for p in range(0, x.shape[0], 2):
            out[p : p + 2] = x[p : p + 2] @ self.w_ih + self.b
        return out[:n]

    def input_gate_columns(self, frames: np.ndarray) -> np.ndarray:
        """``input_gates`` as columns (4H, n), by ``W.T @ x.T`` products (only where ``_transposed_ok(2)``)."""
        x = np.ascontiguousarray(frames[:, : self.frame_dim])
        n = x.shape[0]
        if n % 2:
            x = np.concatenate([x, x[-1:]])
        if x.shape[0] == 2:  # a control tick's two arms: one product, no copy
            g = self._w_ih_t @ x.T
            g += self._b_col
            return g[:, :n]
        out = np.empty((self.b.shape[0], x.shape[0]), np.float32)
        for p in range(0, x.shape[0], 2):
            out[:, p : p + 2] = self._w_ih_t @ x[p : p + 2].T + self._b_col
        return out[:, :n]

    @one_blas_thread
    def mean_action(self, obs: np.ndarray, gates: np.ndarray | None = None) -> np.ndarray:
        """obs (B, T, frame_dim) float32 -> normalised actions (B, act_dim) in [-1, 1].

        ``gates`` (B, T, 4H): ``input_gates`` of obs's frames when the caller has them (else computed)."""
        b, t, _ = obs.shape
        if gates is None:
            gates = self.input_gates(obs.reshape(b * t, -1)).reshape(b, t, -1)
        if self._transposed_ok(b):
            return self.mean_action_columns(obs, [gates[:, k].T for k in range(t)])
        x = self._lstm_rows(gates)
        for j, (w, bias) in enumerate(self.layers):
            x = x @ w + bias
            if j < 2:
                np.maximum(x, 0, out=x)
        mu = x[:, : self.act_dim]
        return np.tanh(mu + self._goal_prior(obs) if self.residual else mu)

    @one_blas_thread
    def mean_action_columns(self, obs: np.ndarray, gates: Sequence[np.ndarray]) -> np.ndarray:
        """``mean_action`` from the input gates as columns, one (4H, B) array per frame (the layout
        ``input_gate_columns`` gives; only where ``_transposed_ok(B)``)."""
        return self._head(self._lstm_columns(gates), obs)

    @one_blas_thread
    def mean_action_carried(
        self, obs: np.ndarray, prev_g: np.ndarray, cur_g: np.ndarray, first: tuple | None = None
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """``mean_action_columns(obs, [prev_g, cur_g])`` for two frames, and the LSTM's first step (h, c)
        on the current frames, for the next call (whose previous frames they are): a first step depends on
        its frame alone, so ``first``, that of the previous frames kept from the call that had them as
        current frames, stands in for computing it from prev_g. The last step and the next call's first
        run as one pass over both (same arithmetic element by element as ``_lstm_columns``)."""
        hd, k = self.hidden, cur_g.shape[1]
        if first is None:
            gg = np.tanh(prev_g[2 * hd : 3 * hd])
            s = _sigmoid_into(prev_g, np.empty_like(prev_g))
            c1 = s[:hd] * gg
            h1 = np.tanh(c1)
            h1 *= s[3 * hd :]
        else:
            h1, c1 = first
        g = np.empty((4 * hd, 2 * k), np.float32)  # columns: the last step, then the next call's first
        np.add(self._w_hh_t @ h1, cur_g, out=g[:, :k])  # x + W_hh h
        g[:, k:] = cur_g
        gg = np.tanh(g[2 * hd : 3 * hd])
        _sigmoid_into(g, g)
        c = g[:hd] * gg
        c[:, :k] += g[hd : 2 * hd, :k] * c1  # f c + i gg for the last step (i gg alone for a first)
        h = np.tanh(c)
        h *= g[3 * hd :]
        return self._head(np.ascontiguousarray(h[:, :k]), obs), (h[:, k:].copy(), c[:, k:].copy())

    def _head(self, x: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The MLP on the LSTM's last hidden state as columns (H, B), and tanh of the mean (B, act_dim)."""
        for j, (w, bias) in enumerate(self._layers_t):
            x = w @ x
            x += bias  # w @ x + bias, in place (the same sums)
            if j < 2:
                np.maximum(x, 0, out=x)
        mu = x[: self.act_dim].T
        return np.tanh(mu + self._goal_prior(obs) if self.residual else mu)

    def _lstm_rows(self, xs: np.ndarray) -> np.ndarray:
        """The LSTM's last hidden state (B, H) from the input gates (B, T, 4H), a row per arm."""
        h = c = None  # zero state: the first step skips h @ W_hh and f * c, which add exact zeros
        hd = self.hidden  # gate slices, not np.split: the same views at a fraction of the call cost
        for k in range(xs.shape[1]):
            g = xs[:, k] if h is None else xs[:, k] + h @ self.w_hh
            i, f, gg, o = g[:, :hd], g[:, hd : 2 * hd], g[:, 2 * hd : 3 * hd], g[:, 3 * hd :]
            c = _sigmoid(i) * np.tanh(gg) if c is None else _sigmoid(f) * c + _sigmoid(i) * np.tanh(gg)
            h = _sigmoid(o) * np.tanh(c)
        return h

    def _lstm_columns(self, xs: Sequence[np.ndarray]) -> np.ndarray:
        """``_lstm_rows`` in the column layout (H, B) from one (4H, B) input gate array per frame: every
        gate block a contiguous slice, every product ``W.T @ h``; the same arithmetic element by element."""
        h = c = None
        hd = self.hidden
        for x in xs:
            # s: ``_sigmoid`` of the gates: i, f and o (and g's block, unused: one pass instead of three)
            if h is None:
                gg = np.tanh(x[2 * hd : 3 * hd])
                s = _sigmoid_into(x, np.empty_like(x))  # the input products stay (the caller keeps them)
            else:
                s = self._w_hh_t @ h
                s += x  # x + W_hh h
                gg = np.tanh(s[2 * hd : 3 * hd])
                _sigmoid_into(s, s)
            if c is None:
                c = s[:hd] * gg
            else:
                c = s[hd : 2 * hd] * c
                c += s[:hd] * gg
            h = np.tanh(c)
            h *= s[3 * hd :]
        return h


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (np.tanh(0.5 * x) + 1.0)


def _sigmoid_into(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``_sigmoid(x)`` written into ``out`` (which may be x), step by step the same arithmetic."""
    np.multiply(x, 0.5, out=out)
    np.tanh(out, out=out)
    out += 1.0
    out *= 0.5
    return out
