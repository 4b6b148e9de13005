"""The operator's use cases, each written once, over the ports and the store.

The command line and the console are thin front ends over these modules: they collect input,
call one function (or a small class) here and show the result. A rule that decides what an
operator may do (refuse a delete while behaviours use the skill, check a demonstration before
the overwrite question) lives here and nowhere else.

Modules are imported directly (``from engine.operations import teach``); each is about one use
case.
"""
