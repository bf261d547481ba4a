"""The CoTracker3 networks: the shared feature, support and refinement steps, the offline and online models.

Symbols and the algorithm are described in :mod:`gsdit.tracking.cotracker`.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gsdit.tracking.cotracker.blocks import (
    CoTracker3Config,
    FeatureEncoder,
    Mlp,
    UpdateFormer,
    neighbourhood_offsets,
    posenc,
    sample_features,
    sincos_1d,
)

__all__ = ["CoTracker3Offline", "CoTracker3Online"]


class _CoTracker3(nn.Module):
    """Parts shared by the offline and the online model (module names = checkpoint keys).

    Symbols: B batch, T frames, N tracks, C = latent_dim, P = (2r+1)² neighbourhood points, L levels.
    ``queries`` [B, N, 3] are (t_q, x_q, y_q) with positions in model pixels, integer-centred.
    """

    def __init__(self, config: CoTracker3Config | None = None) -> None:
        super().__init__()
        self.config = cfg = config or self.default_config()
        self.stride = cfg.stride
        self.model_resolution = tuple(cfg.model_resolution)
        self.fnet = FeatureEncoder(cfg.latent_dim, cfg.stride)
        self.updateformer = UpdateFormer(cfg)
        p = (2 * cfg.corr_radius + 1) ** 2
        self.corr_mlp = Mlp(p * p, cfg.corr_hidden, cfg.corr_dim, tanh_gelu=False)
        self.register_buffer("time_emb", sincos_1d(cfg.input_dim, cfg.window_len))

    @staticmethod
    def default_config() -> CoTracker3Config:
        return CoTracker3Config()

    # 1. Features
    def encode(
        self,
        video: Tensor,  # [B, T, 3, H, W] float in [0, 255], H, W multiples of stride
        chunk: int = 16,  # frames per CNN call (memory only: the CNN works frame by frame)
    ) -> list[Tensor]:  # L × [B, T, C, H/s/2^l, W/s/2^l], unit-norm feature vectors
        B, T, _, H, W = video.shape
        assert H % self.stride == 0 and W % self.stride == 0, (H, W, self.stride)
        flat = video.reshape(B * T, 3, H, W)
        feats = []
        for i in range(0, B * T, chunk):
            f = self.fnet(2.0 * (flat[i : i + chunk] / 255.0) - 1.0)
            f = f / f.square().sum(1, keepdim=True).clamp_min(1e-12).sqrt()
            feats.append(f.to(video.dtype))
        f = torch.cat(feats).view(B, T, -1, H // self.stride, W // self.stride)
        pyramid = [f]
        for _ in range(self.config.corr_levels - 1):
            g = F.avg_pool2d(f.flatten(0, 1), 2, stride=2)
            f = g.view(B, T, *g.shape[1:])
            pyramid.append(f)
        return pyramid

    # 2. Track features
    def _support(
        self,
        pyramid: list[Tensor],  # L × [B, T, C, h, w]
        t_q: Tensor,  # [B, N] long
        xy_q: Tensor,  # [B, N, 2] in level-0 feature pixels
    ) -> list[Tensor]:  # L × [B, N, P, C]: features around x_q in frame t_q
        off = neighbourhood_offsets(self.config.corr_radius, xy_q.device)
        P = off.shape[0]
        out = []
        for lvl, f in enumerate(pyramid):
            B, T, C = f.shape[:3]
            assert int(t_q.min()) >= 0 and int(t_q.max()) < T, (t_q.min(), t_q.max(), T)
            pts = xy_q[:, :, None] / 2**lvl + off  # [B, N, P, 2]
            sup = f.new_zeros(*pts.shape[:3], C)
            for b in range(B):
                for t in torch.unique(t_q[b]).tolist():  # queries grouped by their frame
                    sel = t_q[b] == t
                    found = sample_features(f[b, t][None], pts[b, sel].reshape(1, -1, 2))  # [1, n·P, C]
                    sup[b, sel] = found.view(-1, P, C)
            out.append(sup)
        return out

    def _time_embedding(self, T: int, dtype: torch.dtype) -> Tensor:  # [1, T, D]
        """The stored S-frame embedding, linearly resampled to T frames when T ≠ S."""
        if T == self.time_emb.shape[1]:
            return self.time_emb
        emb = F.interpolate(self.time_emb.float().permute(0, 2, 1), size=T, mode="linear")
        return emb.permute(0, 2, 1).to(dtype)

    # 3. Iterative update
    def _refine(
        self,
        pyramid: list[Tensor],  # L × [B, T, C, h, w]
        coords: Tensor,  # [B, T, N, 2] level-0 feature pixels
        support: list[Tensor],  # L × [B, N, P, C]
        vis: Tensor,  # [B, T, N] logits
        conf: Tensor,  # [B, T, N] logits
        iters: int,
    ) -> tuple[Tensor, Tensor, Tensor]:  # coords, vis, conf after ``iters`` updates
        B, T, N, _ = coords.shape
        off = neighbourhood_offsets(self.config.corr_radius, coords.device)
        P = off.shape[0]
        h_m, w_m = self.model_resolution
        scale = coords.new_tensor([w_m, h_m, w_m, h_m]) / self.stride
        time_emb = self._time_embedding(T, coords.dtype)
        for _ in range(iters):
            # 4D correlation of each level: <f_t(x_t + δ), f_q(x_q + δ')> for all δ, δ' -> corr_mlp
            corr = []
            for lvl, (f, sup) in enumerate(zip(pyramid, support, strict=True)):
                C = f.shape[2]
                pts = coords[:, :, :, None] / 2**lvl + off  # [B, T, N, P, 2]
                feat = sample_features(f.flatten(0, 1), pts.reshape(B * T, N * P, 2)).view(B, T, N, P, C)
                volume = torch.einsum("btnpc,bnqc->btnpq", feat, sup.to(feat.dtype))
                corr.append(self.corr_mlp(volume.reshape(B, T, N, P * P)))
            # displacements to the next and from the previous frame, normalised by the feature map size
            fwd = F.pad(coords[:, :-1] - coords[:, 1:], (0, 0, 0, 0, 0, 1))
            bwd = F.pad(coords[:, 1:] - coords[:, :-1], (0, 0, 0, 0, 1, 0))
            rel = posenc(torch.cat([fwd, bwd], dim=-1) / scale)
            x = torch.cat([vis[..., None], conf[..., None], *corr, rel], dim=-1)  # [B, T, N, D]
            x = x.permute(0, 2, 1, 3) + time_emb[:, None]  # [B, N, T, D]
            delta = self.updateformer(x).permute(0, 2, 1, 3).to(coords.dtype)  # [B, T, N, 4]
            coords = coords + delta[..., :2]  # x_t ← x_t + Δx_t
            vis = vis + delta[..., 2]
            conf = conf + delta[..., 3]
        return coords, vis, conf

    def forward(
        self,
        video: Tensor,  # [B, T, 3, H, W] float in [0, 255]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels, integer-centred
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        return self.track(self.encode(video), queries, iters)

    def track(self, pyramid: list[Tensor], queries: Tensor, iters: int = 4) -> tuple[Tensor, Tensor, Tensor]:
        raise NotImplementedError


class CoTracker3Offline(_CoTracker3):
    """CoTracker3, offline: all T frames at once, queries at any frame (``scaled_offline.pth``)."""

    def track(
        self,
        pyramid: list[Tensor],  # from :meth:`encode`: L × [B, T, C, h, w]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        B, T = pyramid[0].shape[:2]
        N = queries.shape[1]
        t_q = queries[..., 0].long()
        xy_q = queries[..., 1:3].to(pyramid[0].dtype) / self.stride
        support = self._support(pyramid, t_q, xy_q)
        coords = xy_q[:, None].expand(B, T, N, 2)  # every frame starts at the query position
        zeros = coords.new_zeros(B, T, N)
        coords, vis, conf = self._refine(pyramid, coords, support, zeros, zeros, iters)
        return coords * self.stride, torch.sigmoid(vis), torch.sigmoid(conf)


class CoTracker3Online(_CoTracker3):
    """CoTracker3, online: windows of S frames sliding by S/2 (state dict of ``scaled_online.pth``).

    :meth:`track` runs the windows over a whole video (the official online model's non-streaming pass):
    a window starts, for tracks queried before its overlap with the previous window, from the previous
    window's estimates there (the last one repeated to the window's end); tracks queried after the
    window's end take part with zero features. Tracks are only meaningful from their query frame on.
    """

    @staticmethod
    def default_config() -> CoTracker3Config:
        return CoTracker3Config(window_len=16)

    def track(
        self,
        pyramid: list[Tensor],  # from :meth:`encode`: L × [B, T, C, h, w]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        B, T = pyramid[0].shape[:2]
        N = queries.shape[1]
        S = self.config.window_len
        step = S // 2
        pad = (S - T % S) % S  # the video is padded by its last frame to whole windows
        if pad:
            pyramid = [torch.cat([f, f[:, -1:].expand(-1, pad, -1, -1, -1)], dim=1) for f in pyramid]
        t_q = queries[..., 0].long()
        xy_q = queries[..., 1:3].to(pyramid[0].dtype) / self.stride
        support = self._support(pyramid, t_q, xy_q)

        xy_out = xy_q.new_zeros(B, T, N, 2)
        vis_out, conf_out = xy_q.new_zeros(B, T, N), xy_q.new_zeros(B, T, N)
        coords = xy_q[:, None].expand(B, S, N, 2)
        vis, conf = xy_q.new_zeros(B, S, N), xy_q.new_zeros(B, S, N)
        n_windows = max(1, (T - S + step - 1) // step + 1)
        for ind in range(0, step * n_windows, step):
            if ind > 0:
                overlap = S - step
                known = (t_q < ind + overlap)[:, None]  # [B, 1, N]

                def carry(a: Tensor) -> Tensor:  # [B, overlap, ...] -> [B, S, ...], last frame repeated
                    return torch.cat([a, a[:, -1:].expand(-1, step, *a.shape[2:])], dim=1)

                coords = torch.where(
                    known[..., None], carry(xy_out[:, ind : ind + overlap] / self.stride), coords
                )
                vis = torch.where(known, carry(vis_out[:, ind : ind + overlap]), vis)
                conf = torch.where(known, carry(conf_out[:, ind : ind + overlap]), conf)
            active = (t_q < ind + S)[:, :, None, None]  # [B, N, 1, 1]
            window = [f[:, ind : ind + S] for f in pyramid]
            c, v, k = self._refine(window, coords, [s * active for s in support], vis, conf, iters)
            n = min(T - ind, S)
            xy_out[:, ind : ind + n] = c[:, :n] * self.stride
            vis_out[:, ind : ind + n] = v[:, :n]
            conf_out[:, ind : ind + n] = k[:, :n]
        return xy_out, torch.sigmoid(vis_out), torch.sigmoid(conf_out)
