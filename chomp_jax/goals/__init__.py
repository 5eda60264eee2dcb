"""Pose goals: the goal type, batched inverse kinematics and planning to a pose.

``pose`` (``PoseGoal``, pose errors), ``ik`` (``ik``, ``IKResult``) and ``plan``
(``plan_to_pose``, ``PosePlanResult``) sit in different layers (see ARCHITECTURE.md); this
package file imports none of them, so a low layer may import ``chomp_jax.goals.pose`` alone.
The flat API (``chomp_jax.PoseGoal``, ``chomp_jax.ik``, ``chomp_jax.plan_to_pose``)
re-exports them.
"""
