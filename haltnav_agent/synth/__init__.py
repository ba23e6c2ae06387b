"""Failure-injection data synthesis and fine-tuning of the halting model.

- :mod:`~haltnav_agent.synth.physics` (with :mod:`~haltnav_agent.synth.bottlenecks`): obstacles
  injected at bottleneck passages of expert routes in the simulator, frames with and without.
- :mod:`~haltnav_agent.synth.perturb`: the OpenCV compositor that edits any RGB(-D) image into an
  obstructed one; :mod:`~haltnav_agent.synth.diffusion`: the diffusers backend (``[diffusion]``).
- :mod:`~haltnav_agent.synth.dataset`: the scene-split JSON Lines writer and ``CARD.md``;
  :mod:`~haltnav_agent.synth.records` reads a dataset back.
- :mod:`~haltnav_agent.synth.lora`: LoRA SFT of a VLM (``[train]``);
  :mod:`~haltnav_agent.synth.head`: training the small RGB-D halting head;
  :mod:`~haltnav_agent.synth.evaluate`: the head next to the depth scorer on a split.

The scorers these train (``halting_head``, ``lora_vlm``) and the one scorer evaluation live in
:mod:`haltnav_agent.rvh`: synth makes data and trains.

Nothing heavy is imported here: torch, transformers, peft and diffusers load only inside the
functions that need them.
"""
