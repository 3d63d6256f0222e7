``benchmarks/bench_head.py`` measures the VGGT-sized head at 518×518 (M = 8, B = 1, fp32,
``no_grad``) against a single-instance DPT head of the same size. Both are measured in the same
run, and each configuration's multiply-accumulates are counted (convolutions and matrix
products, with ``torch.utils.flop_counter`` on the meta device). Where the convolutions are
compute-bound, the ratio of the counts is the floor of the time ratio, whatever the
implementation.

.. list-table::
   :header-rows: 1

   * - configuration
     - GMAC
     - GMAC × single
     - median time
     - × single
     - extra peak memory
   * - ``DPTHead``, 1 instance (reference)
     - 143.6
     - 1.00×
     - 1.31 s
     - 1.00×
     - 854 MiB
   * - **SymmetryHead, default** (``"path"``), M = 8, ``instance_chunk_size=2``
     - 648.9
     - 4.52×
     - **7.79 s**
     - **5.94×**
     - **1209 MiB**
   * - M = 8, ``"skip"``, chunks of 2
     - 648.8
     - 4.52×
     - 8.04 s
     - 6.13×
     - 1178 MiB
   * - M = 8, ``"path"``, all 8 folded
     - 648.9
     - 4.52×
     - 9.93 s
     - 7.58×
     - 3545 MiB
   * - M = 8, ``"none"`` (w/o FiLM: one pass, 2·M maps)
     - 145.0
     - 1.01×
     - 1.36 s
     - 1.03×
     - 848 MiB

The numbers come from this project's 2-core x86 CPU (an Intel Xeon with AVX-512 and AMX; torch
2.13 CPU build, 2 threads). Each is the median of 5 runs after a warm-up, with each configuration
in a fresh process. Memory is the peak-RSS delta: ``ru_maxrss`` after the runs minus the RSS just
before the first forward.

The machine is shared and noisy, and the M = 8 runs vary the most. Two more runs of
``single,path-chunk2,single`` gave:

- 1.31 s and 7.24 s, that is 5.55× by the medians and 5.02× by the minima;
- 1.33 s and 6.76 s, that is 5.08× by the medians and 5.12× by the minima.

So the default head costs 1.11–1.31× its multiply-accumulate floor of 4.52×, and 1.11–1.13× by
the minima.

A profile of one forward of each (``torch.profiler``, 2 threads) shows where the rest goes:

- **Convolutions run at the same speed in both heads**: 1.09 s for the single head and 4.95 s for
  M = 8, about 131 GMAC/s each.
- **The gap is per-instance resampling and position adds at the output resolution.** Bilinear
  upsampling takes 0.09 s against 0.72 s, and additions 0.05 s against 0.31 s. These scale with M,
  while the shared convolutions do not.
- **FiLM and its LayerNorm take under 0.15 s** of the 6.6 s.

In that profile the time ratio is 4.65×, or 1.03× the floor. Extra memory with chunks of 2 is
1.2 GB, under the 2 GB target; folding all 8 needs 3.5 GB.

What was done about the cost:

- **The default placement shares each block's first residual unit across instances.** With
  ``"path"`` (the paper's), as with ``"skip"``, ``RCU1(L_k)`` runs once per image. That saves 27 %
  of the multiply-accumulates of ``"lateral"`` at M = 8.
- **The per-pixel LayerNorm of ``"path"`` takes its channel means as batched products.** That is
  about 1.8× faster than strided reductions on a CPU, with the same values (two-pass, so large
  means do not cancel the variance).
- **At inference, FiLM modulates the fresh normalised map in place.** This was the one cost
  ``"path"`` added over ``"skip"``, and ``"path"`` now runs as fast as ``"skip"``.
- **The fusion blocks project before resizing.** This is the same function as VGGT's order at
  4 % fewer operations, for any head.
- **1×1 convolutions run as batched matrix products.**

bf16 autocast (this CPU runs it on AMX) halves the time of both heads, but not their ratio.
``down_ratio=2`` barely helps, because the fusion blocks and ``output_conv1``, not the final
518² stage, dominate.

**Why M instances cost 4.5× one.** Once FiLM conditions the finest fusion block, everything after
it runs once per instance: the second residual units, ``output_conv1`` at 296² and
``output_conv2`` at 518². That is 72 GMAC per instance, on top of 73 GMAC shared. An exact
reformulation was tried and rejected: a 3×3 convolution after a bilinear upsampling equals nine
1×1 products at the lower resolution, upsampled and shifted. It would reduce the count to about
3×, but the nine upsampled maps cost more memory traffic on this CPU than the products save
(0.33 s against 0.25 s for ``output_conv1``). On a GPU, where one 518² head leaves the device
idle, the folded batch of 8 should cost well under 8× one instance; no GPU was available to
measure it.
