# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Subscriptions read in batches from a timer instead of a callback per message.

rclpy's SingleThreadedExecutor rebuilds its wait set at every wake-up, most of what a message
costs a node. A subscription in a :class:`PolledGroup` is never in that wait set; the node takes
what waits in its queue with :func:`take` (the recorder every ``poll_period``, the collision
watch twice a second).
"""
from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Tuple

from rclpy.callback_groups import CallbackGroup

__all__ = ["PolledGroup", "can_take", "subscribe", "take"]


class PolledGroup(CallbackGroup):
    """A callback group no executor waits on: its subscriptions are read with :func:`take`.

    A node that reads a topic in batches from a timer (the recorder, the collision watch) saves
    the executor's wait-set rebuild and wake-up per message, most of what a message costs
    rclpy's SingleThreadedExecutor.
    """

    def can_execute(self, entity: Any) -> bool:  # noqa: D102 (CallbackGroup's)
        return False

    def beginning_execution(self, entity: Any) -> bool:  # noqa: D102
        return False

    def ending_execution(self, entity: Any) -> None:  # noqa: D102
        pass


def can_take(subscription: Any) -> bool:
    """Whether this rclpy lets a subscription be read directly (:func:`take`)."""
    return hasattr(subscription.handle, "take_message")


def subscribe(node: Any, msg_type: Any, topic: str, callback: Callable[..., None], qos: Any,
              group: PolledGroup, *, raw: bool = False,
              fallback_qos: Any = None) -> Tuple[Any, bool]:
    """A subscription in ``group``, read with :func:`take`; a plain one where rclpy cannot take.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that subscribes.
    msg_type, topic, qos, raw
        As for ``Node.create_subscription``.
    callback : callable
        Called per message by the executor, only on the fallback subscription (the polled one's
        messages are read with :func:`take`).
    group : PolledGroup
        The group no executor waits on.
    fallback_qos : QoSProfile, optional
        The fallback subscription's QoS (default ``qos``).

    Returns
    -------
    tuple
        ``(subscription, polled)``: polled is False for the fallback (a callback per message).
    """
    sub = node.create_subscription(msg_type, topic, callback, qos, raw=raw, callback_group=group)
    if can_take(sub):
        return sub, True
    node.destroy_subscription(sub)
    return node.create_subscription(msg_type, topic, callback,
                                    qos if fallback_qos is None else fallback_qos, raw=raw), False


def take(subscription: Any) -> Optional[Tuple[Any, Dict[str, Any]]]:
    """The next (message, info) waiting in ``subscription``'s queue, or None if it is empty.

    Parameters
    ----------
    subscription : rclpy.subscription.Subscription
        A subscription of a :class:`PolledGroup` (raw: the message is its serialized bytes).

    Returns
    -------
    tuple or None
        ``(message, message_info)`` as the subscription's callback would get them.
    """
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, subscription.raw)
