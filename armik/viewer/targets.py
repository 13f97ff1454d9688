"""Framebuffers the renderer draws into: a multisampled scene target and the shadow target.

SDL's offscreen driver reports 4 samples when asked for them but blends none (measured, see
docs), so the scene is drawn into a framebuffer object of our own with multisampled colour and
depth/stencil renderbuffers and resolved into the window's back buffer with
``glBlitFramebuffer``. The same path serves a real window, the offscreen renderer and video.

Both classes make their GL objects on first use (a GL context must be current then), never in
the constructor.
"""

from __future__ import annotations

from OpenGL import GL


class SceneTarget:
    """A multisampled colour + depth/stencil framebuffer of the window's size.

    :meth:`bind` (re)creates it when the size changes; with ``samples`` 0, or when the driver
    refuses the framebuffer, drawing goes straight to the window (``samples`` then reads 0).
    """

    def __init__(self, samples: int = 4) -> None:
        self.wanted = samples
        self.samples = 0
        self.size = (0, 0)
        self._fbo = 0
        self._rbs: list[int] = []
        self._failed = False
        self.bound = False
        self._bg_fbo = 0  # a copy of the colour samples: background and floor
        self._bg_rb: list[int] = []
        self._bg_size = (0, 0)

    def _release(self) -> None:
        if self._fbo:
            GL.glDeleteFramebuffers(1, [self._fbo])
            GL.glDeleteRenderbuffers(len(self._rbs), self._rbs)
        self._fbo, self._rbs, self.samples = 0, [], 0

    def _create(self, size: tuple[int, int]) -> None:
        self._release()
        self.size = size
        if self.wanted <= 0 or self._failed:
            return
        samples = min(self.wanted, int(GL.glGetIntegerv(GL.GL_MAX_SAMPLES)))
        if samples < 2:
            self._failed = True
            return
        w, h = max(1, size[0]), max(1, size[1])
        fbo = int(GL.glGenFramebuffers(1))
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        color, depth = (int(x) for x in GL.glGenRenderbuffers(2))
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, color)
        GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples, GL.GL_RGBA8, w, h)
        GL.glFramebufferRenderbuffer(
            GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, color
        )
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, depth)
        GL.glRenderbufferStorageMultisample(
            GL.GL_RENDERBUFFER, samples, GL.GL_DEPTH24_STENCIL8, w, h
        )
        GL.glFramebufferRenderbuffer(
            GL.GL_FRAMEBUFFER, GL.GL_DEPTH_STENCIL_ATTACHMENT, GL.GL_RENDERBUFFER, depth
        )
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, 0)
        self._fbo, self._rbs = fbo, [color, depth]
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            self._release()
            self._failed = True
            return
        self.samples = samples

    def bind(self, size: tuple[int, int]) -> None:
        """Draw into the target from now on (into the window if there is none)."""
        if size != self.size:
            self._create(size)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        if self._fbo:
            GL.glEnable(GL.GL_MULTISAMPLE)
        self.bound = True

    def rebind(self) -> None:
        """Back to the target after drawing elsewhere (the shadow pass)."""
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        w, h = self.size
        GL.glViewport(0, 0, w, h)

    def save_background(self) -> bool:
        """Copy the target's colour samples (what is drawn so far: background and floor) into
        a second multisampled buffer, for :meth:`restore_background` in later frames (a
        sample-for-sample copy: ~0.4 ms at 960x540 on llvmpipe, where clearing and drawing the
        floor again cost ~10 ms). False if there is no multisampled target."""
        if not self._fbo:
            return False
        w, h = self.size
        if self._bg_fbo == 0 or self._bg_size != self.size:
            self._release_background()
            fbo = int(GL.glGenFramebuffers(1))
            rb, depth = (int(x) for x in GL.glGenRenderbuffers(2))
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rb)
            GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, self.samples, GL.GL_RGBA8,
                                                max(1, w), max(1, h))
            GL.glFramebufferRenderbuffer(
                GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, rb
            )
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, depth)
            GL.glRenderbufferStorageMultisample(
                GL.GL_RENDERBUFFER, self.samples, GL.GL_DEPTH24_STENCIL8, max(1, w), max(1, h)
            )
            GL.glFramebufferRenderbuffer(
                GL.GL_FRAMEBUFFER, GL.GL_DEPTH_STENCIL_ATTACHMENT, GL.GL_RENDERBUFFER, depth
            )
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, 0)
            ok = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER) == GL.GL_FRAMEBUFFER_COMPLETE
            self._bg_fbo, self._bg_rb, self._bg_size = fbo, [rb, depth], self.size
            if ok:  # its depth and stencil stay cleared: restored with the colour
                GL.glClearDepth(1.0)
                GL.glClearStencil(0)
                GL.glDepthMask(GL.GL_TRUE)
                GL.glDisable(GL.GL_SCISSOR_TEST)
                GL.glClear(GL.GL_DEPTH_BUFFER_BIT | GL.GL_STENCIL_BUFFER_BIT)
            if not ok:
                self._release_background()
                GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
                return False
        self._blit(self._fbo, self._bg_fbo)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        return True

    def restore_background(self) -> None:
        """Overwrite the target's colour samples with the last :meth:`save_background`, and
        its depth and stencil with cleared ones (a copy costs half of llvmpipe's clear of
        4x depth samples: ~1.3 ms instead of ~2.7 at 960x540)."""
        self._blit(self._bg_fbo, self._fbo, depth=True)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)

    def _blit(self, src: int, dst: int, depth: bool = False) -> None:
        w, h = self.size
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, src)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, dst)
        bits = GL.GL_COLOR_BUFFER_BIT
        if depth:
            bits |= GL.GL_DEPTH_BUFFER_BIT | GL.GL_STENCIL_BUFFER_BIT
        GL.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, bits, GL.GL_NEAREST)

    def _release_background(self) -> None:
        if self._bg_fbo:
            GL.glDeleteFramebuffers(1, [self._bg_fbo])
            GL.glDeleteRenderbuffers(len(self._bg_rb), self._bg_rb)
        self._bg_fbo, self._bg_rb, self._bg_size = 0, [], (0, 0)

    def resolve(self) -> None:
        """Average the samples into the window's back buffer; later drawing goes there."""
        if not self.bound:
            return
        self.bound = False
        if not self._fbo:
            return
        w, h = self.size
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._fbo)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, 0)
        GL.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL.GL_COLOR_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)


class ShadowTarget:
    """A square RGBA8 texture (plus depth) that the shadow pass draws into."""

    def __init__(self, size: int = 512) -> None:
        self.size = size
        self.texture = 0
        self._fbo = 0
        self._depth = 0

    def _create(self) -> None:
        n = self.size
        self.texture = int(GL.glGenTextures(1))
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.texture)
        GL.glTexImage2D(
            GL.GL_TEXTURE_2D, 0, GL.GL_RGBA8, n, n, 0, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, None
        )
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAX_LEVEL, 0)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_LINEAR)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_S, GL.GL_CLAMP_TO_EDGE)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_T, GL.GL_CLAMP_TO_EDGE)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        self._fbo = int(GL.glGenFramebuffers(1))
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        GL.glFramebufferTexture2D(
            GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_TEXTURE_2D, self.texture, 0
        )
        self._depth = int(GL.glGenRenderbuffers(1))
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._depth)
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24, n, n)
        GL.glFramebufferRenderbuffer(
            GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, self._depth
        )
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, 0)

    def begin(self) -> None:
        """Bind and clear (no occluder anywhere); the caller draws, then calls :meth:`end`."""
        if not self._fbo:
            self._create()
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        GL.glViewport(0, 0, self.size, self.size)
        GL.glDisable(GL.GL_MULTISAMPLE)
        GL.glClearColor(0.0, 0.0, 0.0, 0.0)
        GL.glClearDepth(1.0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)

    def end(self) -> None:
        """Done drawing (the caller rebinds its own target). No mipmaps: llvmpipe builds
        them with a pipeline flush, and the receiver filters with taps instead."""
        GL.glEnable(GL.GL_MULTISAMPLE)
