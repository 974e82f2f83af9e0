"""The machine line every benchmark prints: the CPU is named with its family/model/stepping."""
from benchmarks._machine import cpu_name, machine_line

ZEN1 = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 23
model\t\t: 1
model name\t: AMD EPYC
stepping\t: 2

processor\t: 1
cpu family\t: 25
model\t\t: 17
model name\t: Other
stepping\t: 0
"""


def test_cpu_name_adds_family_model_and_stepping_of_the_first_processor():
    assert cpu_name(ZEN1) == "AMD EPYC (family 23, model 1, stepping 2)"


def test_cpu_name_without_ids_is_the_bare_model_name():
    assert cpu_name("processor\t: 0\nmodel name\t: Some ARM core\n") == "Some ARM core"


def test_cpu_name_without_a_model_name_falls_back_to_platform():
    assert cpu_name("processor\t: 0\n") not in ("", None)


def test_machine_line_names_cpus_and_load():
    line = machine_line()
    assert "logical CPUs" in line and "load average" in line
