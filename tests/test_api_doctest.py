"""The examples in the top-level ``cmr_kb`` docstring run, and pass, in the suite.

They assert analytic values: a cantilever's first two frequencies against
beta L = 1.8751 and 4.6941, the shipped ClMass link against the root of the
tip-mass frequency equation, identification of the form a packet came from,
and a design that stabilizes the plant.
"""

import doctest

import cmr_kb


def test_the_package_docstring_examples_pass():
    result = doctest.testmod(cmr_kb, optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.attempted >= 14 and result.failed == 0


def test_the_main_entry_points_are_exported_from_cmr_kb():
    import cmr_kb.control
    import cmr_kb.identify
    import cmr_kb.kb
    import cmr_kb.loop
    import cmr_kb.modal

    assert cmr_kb.load_knowledge is cmr_kb.kb.load_knowledge
    assert cmr_kb.identify_model is cmr_kb.identify.identify_model
    assert cmr_kb.design_controller is cmr_kb.control.design_controller
    assert cmr_kb.ModalPacket is cmr_kb.modal.ModalPacket
    assert cmr_kb.run_scenario is cmr_kb.loop.run_scenario
    assert {"BeamSpec", "solve_modes", "identify_cycle", "Monitor"} <= set(cmr_kb.__all__) <= set(dir(cmr_kb))
